// The batch peer: every .glb of a folder read and written by gltf-transform's NodeIO (the
// library behind `gltf-transform copy`, all its extensions registered), in one node process,
// so that start-up is paid once, as by `retime smooth FOLDER -o OUT -j 1`.
//
//     node benchmarks/copy_many.mjs IN_FOLDER OUT_FOLDER
import { mkdirSync, readdirSync } from "node:fs";
import { join } from "node:path";
import { NodeIO } from "@gltf-transform/core";
import { ALL_EXTENSIONS } from "@gltf-transform/extensions";

const [src, dst] = process.argv.slice(2);
const io = new NodeIO().registerExtensions(ALL_EXTENSIONS);
mkdirSync(dst, { recursive: true });
for (const name of readdirSync(src).filter((n) => n.endsWith(".glb")).sort()) {
  const doc = await io.read(join(src, name));
  await io.write(join(dst, name), doc);
}
