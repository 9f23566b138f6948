#!/usr/bin/env node
// Load a .gltf/.glb with three.js' GLTFLoader in Node (no DOM) and sample every animation track.
//
// Usage:
//   node sample.mjs FILE [--times JSON_LIST | --between | --keys | --all]
//                        [--mode interpolant|mixer|both] [--path translation,rotation,...]
//
// Times:
//   --times '[0, 0.5, 1]'  the same absolute times (seconds) for every track
//   --between (default)    per track, the quarter, mid and three-quarter points between
//                          consecutive keys: t_k + d/4, t_k + d/2, t_k + 3d/4 (d = t_{k+1} - t_k)
//   --keys                 per track, its key times
//   --all                  per track, the key times and the --between times, sorted
// Modes:
//   interpolant (default)  track.createInterpolant().evaluate(t) with a Float64 result buffer,
//                          which is what AnimationMixer does internally
//   mixer                  the real playback path: one AnimationMixer per clip, its action LoopOnce +
//                          clampWhenFinished, action.reset() then mixer.setTime(t) before every
//                          sample, and the bound property (e.g. node.position) is read back
//   both                   both; the interpolant results go to "values", the mixer's to "mixerValues"
//
// Output (stdout, one JSON document):
//   {"file", "mode", "threeRevision", "clips": [{"index", "name", "duration", "tracks": [{
//       "name": "Box.position",        three's track name (node name + three property)
//       "node": 2, "nodeName": "Box",  glTF node index (null if unknown) and glTF node name
//       "channel": 0, "sampler": 0,    glTF channel / sampler indices within the animation
//       "path": "translation",         glTF channel target path
//       "property": "position",        three property
//       "interpolation": "LINEAR",     glTF sampler interpolation
//       "itemSize": 3,                 numbers per sampled value
//       "keyTimes": [...],             the track's input times
//       "times": [...], "values": [[x, y, z], ...], ("mixerValues": [[...], ...])
//   }]}]}
//
// Exit codes: 0 ok, 2 usage, 3 refused (sampler output count does not match its input count: three's
// CUBICSPLINE interpolant would loop forever), 1 any other failure. Errors go to stderr.

import fs from 'node:fs';
import path from 'node:path';

// Keep stdout clean for the JSON document: three logs through console.*.
console.log = (...args) => process.stderr.write(args.map(String).join(' ') + '\n');
console.info = console.log;

// Minimal browser globals. GLTFLoader refers to `self` for URL/Blob when it decodes embedded images;
// texture decoding itself is stubbed below, these only keep incidental references from throwing.
if (typeof globalThis.self === 'undefined') globalThis.self = globalThis;
if (typeof globalThis.window === 'undefined') globalThis.window = globalThis;
if (typeof globalThis.document === 'undefined') {
  globalThis.document = {
    createElementNS: () => ({ style: {}, addEventListener() {}, removeEventListener() {} }),
    createElement: () => ({ style: {}, addEventListener() {}, removeEventListener() {} }),
  };
}

const THREE = await import('three');
const { GLTFLoader } = await import('three/addons/loaders/GLTFLoader.js');

class UsageError extends Error {}
class RefusedError extends Error {}

const COMPONENT_COUNT = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4, MAT2: 4, MAT3: 9, MAT4: 16 };

function parseArgs(argv) {
  const opts = { file: null, times: 'between', mode: 'interpolant', paths: null };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const next = () => {
      if (i + 1 >= argv.length) throw new UsageError(`${a} needs a value`);
      return argv[++i];
    };
    if (a === '--times') {
      const v = JSON.parse(next());
      if (!Array.isArray(v) || !v.every((x) => typeof x === 'number' && Number.isFinite(x))) {
        throw new UsageError('--times needs a JSON list of finite numbers');
      }
      opts.times = v;
    } else if (a === '--between') opts.times = 'between';
    else if (a === '--keys') opts.times = 'keys';
    else if (a === '--all') opts.times = 'all';
    else if (a === '--mode') {
      opts.mode = next();
      if (!['interpolant', 'mixer', 'both'].includes(opts.mode)) {
        throw new UsageError('--mode must be interpolant, mixer or both');
      }
    } else if (a === '--path') opts.paths = new Set(next().split(','));
    else if (a.startsWith('--')) throw new UsageError(`unknown option ${a}`);
    else if (opts.file === null) opts.file = a;
    else throw new UsageError('only one file');
  }
  if (opts.file === null) throw new UsageError('no file given');
  return opts;
}

// ---- reading the file -------------------------------------------------------------------------

function readAsset(file) {
  const buf = fs.readFileSync(file);
  const arrayBuffer = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  let json;
  if (buf.length >= 12 && buf.toString('latin1', 0, 4) === 'glTF') {
    const jsonLength = buf.readUInt32LE(12);
    const chunkType = buf.readUInt32LE(16);
    if (chunkType !== 0x4e4f534a) throw new Error('GLB: first chunk is not JSON');
    json = JSON.parse(buf.toString('utf8', 20, 20 + jsonLength));
  } else {
    json = JSON.parse(buf.toString('utf8'));
  }
  return { arrayBuffer, json };
}

// Refuse what would hang three: a sampler whose output accessor count is not
// (3 for CUBICSPLINE else 1) x (morph target count for weights else 1) x input count.
function checkSamplerCounts(json) {
  const problems = [];
  const accessors = json.accessors || [];
  (json.animations || []).forEach((anim, a) => {
    const samplers = anim.samplers || [];
    samplers.forEach((sampler, s) => {
      const where = `/animations/${a}/samplers/${s}`;
      const input = accessors[sampler.input];
      const output = accessors[sampler.output];
      if (!input || !output) {
        problems.push(`${where}: missing input or output accessor`);
        return;
      }
      const interp = sampler.interpolation || 'LINEAR';
      if (input.count < 1) problems.push(`${where}: input accessor has no keys`);
      if (interp === 'CUBICSPLINE' && input.count < 2) {
        problems.push(`${where}: CUBICSPLINE needs at least 2 keys, has ${input.count}`);
      }
      const perKey = interp === 'CUBICSPLINE' ? 3 : 1;
      // Morph weights: one value per target per key; take the count from a channel's mesh if any.
      let targets = 1;
      for (const ch of anim.channels || []) {
        if (ch.sampler !== s || !ch.target || ch.target.path !== 'weights') continue;
        const node = (json.nodes || [])[ch.target.node];
        const mesh = node && node.mesh !== undefined ? (json.meshes || [])[node.mesh] : undefined;
        const prim = mesh && mesh.primitives && mesh.primitives[0];
        if (prim && prim.targets) targets = prim.targets.length;
        else targets = null;
        break;
      }
      if (targets === null) {
        if (output.count % (perKey * input.count) !== 0) {
          problems.push(`${where}: output count ${output.count} is not a multiple of ` +
            `${perKey} x input count ${input.count} (${interp})`);
        }
        return;
      }
      const expected = perKey * targets * input.count;
      if (output.count !== expected) {
        problems.push(`${where}: ${interp} output count ${output.count} != ` +
          `${perKey} x ${targets > 1 ? `${targets} targets x ` : ''}input count ${input.count} = ${expected}`);
      }
    });
  });
  return problems;
}

function decodeDataUri(uri) {
  const m = /^data:([^,]*?)(;base64)?,(.*)$/s.exec(uri);
  if (!m) throw new Error(`malformed data URI: ${uri.slice(0, 40)}...`);
  const b = m[2] ? Buffer.from(m[3], 'base64') : Buffer.from(decodeURIComponent(m[3]), 'latin1');
  return b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength);
}

// A GLTFLoader plugin that (a) reads buffers from disk / data URIs instead of fetch() (Node's fetch
// has no file: URLs), (b) replaces image decoding by an empty Texture (no DOM, no ImageBitmap), and
// (c) records, for every KeyframeTrack created, the glTF node / channel / sampler it came from.
function nodeHarnessPlugin(dir, trackInfo) {
  return (parser) => {
    const json = parser.json;
    parser.loadBuffer = function (bufferIndex) {
      const def = json.buffers[bufferIndex];
      if (def.uri === undefined) {
        if (bufferIndex === 0 && parser.extensions.KHR_binary_glTF) {
          return Promise.resolve(parser.extensions.KHR_binary_glTF.body);
        }
        return Promise.reject(new Error(`buffer ${bufferIndex} has no uri`));
      }
      try {
        if (def.uri.startsWith('data:')) return Promise.resolve(decodeDataUri(def.uri));
        const b = fs.readFileSync(path.resolve(dir, decodeURIComponent(def.uri)));
        return Promise.resolve(b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength));
      } catch (err) {
        return Promise.reject(err);
      }
    };
    parser.loadImageSource = function (sourceIndex) {
      const def = json.images[sourceIndex];
      const texture = new THREE.Texture();
      texture.userData.mimeType = def.mimeType || null;
      texture.userData.stubbed = true;
      return Promise.resolve(texture);
    };
    const createTracks = parser._createAnimationTracks.bind(parser);
    parser._createAnimationTracks = function (node, inputAccessor, outputAccessor, sampler, target) {
      const tracks = createTracks(node, inputAccessor, outputAccessor, sampler, target) || [];
      let animation = null;
      let channel = null;
      (json.animations || []).some((anim, a) => {
        const c = (anim.channels || []).findIndex((ch) => ch.target === target);
        if (c >= 0) {
          animation = a;
          channel = c;
          return true;
        }
        return false;
      });
      const chDef = animation !== null ? json.animations[animation].channels[channel] : null;
      for (const track of tracks) {
        trackInfo.set(track, {
          animation,
          channel,
          sampler: chDef ? chDef.sampler : null,
          node: target.node ?? null,
          nodeObject: node,
          path: target.path,
          interpolation: sampler.interpolation || 'LINEAR',
        });
      }
      return tracks;
    };
    return { name: 'RETIME_node_harness' };
  };
}

function loadGltf(file, arrayBuffer) {
  const dir = path.dirname(path.resolve(file));
  const trackInfo = new Map();
  const loader = new GLTFLoader();
  loader.register(nodeHarnessPlugin(dir, trackInfo));
  return new Promise((resolve, reject) => {
    loader.parse(arrayBuffer, dir + path.sep, (gltf) => resolve({ gltf, trackInfo }), reject);
  });
}

// ---- sampling ---------------------------------------------------------------------------------

function sampleTimes(track, spec) {
  if (Array.isArray(spec)) return spec.slice();
  const keys = Array.from(track.times);
  const between = [];
  for (let k = 0; k + 1 < keys.length; k++) {
    const t0 = keys[k];
    const d = keys[k + 1] - t0;
    if (!(d > 0)) continue; // non-increasing keys: nothing between them
    between.push(t0 + 0.25 * d, t0 + 0.5 * d, t0 + 0.75 * d);
  }
  if (spec === 'keys') return keys;
  if (spec === 'between') return between;
  return keys.concat(between).sort((a, b) => a - b);
}

function sampleInterpolant(track, times) {
  const interpolant = track.createInterpolant();
  interpolant.resultBuffer = new Float64Array(interpolant.valueSize);
  return times.map((t) => Array.from(interpolant.evaluate(t)));
}

function nodeIndexOf(object, parser) {
  const assoc = parser.associations.get(object);
  return assoc && assoc.nodes !== undefined ? assoc.nodes : null;
}

function mixerRoot(gltf) {
  if (gltf.scenes.length <= 1) return gltf.scene;
  const root = new THREE.Group();
  for (const scene of gltf.scenes) root.add(scene);
  return root;
}

// Play the clip through an AnimationMixer; returns, per track, a list of values (or null when
// the mixer could not bind the track).
function sampleMixer(root, clip, timesPerTrack) {
  const mixer = new THREE.AnimationMixer(root);
  const action = mixer.clipAction(clip);
  action.setLoop(THREE.LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
  const bindings = clip.tracks.map((track) => {
    const binding = new THREE.PropertyBinding(root, track.name);
    binding.bind();
    return binding.node ? binding : null;
  });
  const out = clip.tracks.map(() => []);
  clip.tracks.forEach((track, j) => {
    if (!bindings[j]) {
      out[j] = null;
      return;
    }
    // The sampled value size (a CUBICSPLINE track stores 3 numbers per sampled number).
    const buffer = new Float64Array(track.createInterpolant().valueSize);
    for (const t of timesPerTrack[j]) {
      action.reset(); // a LoopOnce action that reached its end stays paused otherwise
      mixer.setTime(t);
      bindings[j].getValue(buffer, 0);
      out[j].push(Array.from(buffer));
    }
  });
  mixer.stopAllAction();
  mixer.uncacheRoot(root);
  return out;
}

async function main(argv) {
  const opts = parseArgs(argv);
  const { arrayBuffer, json } = readAsset(opts.file);
  const problems = checkSamplerCounts(json);
  if (problems.length) throw new RefusedError(`refusing to sample ${opts.file}:\n  ${problems.join('\n  ')}`);

  const { gltf, trackInfo } = await loadGltf(opts.file, arrayBuffer);
  const parser = gltf.parser;
  const root = opts.mode === 'interpolant' ? null : mixerRoot(gltf);

  const clips = gltf.animations.map((clip, index) => {
    const selected = clip.tracks.map((track) => {
      const info = trackInfo.get(track) || {};
      return !opts.paths || opts.paths.has(info.path);
    });
    const timesPerTrack = clip.tracks.map((track) => sampleTimes(track, opts.times));
    let mixerValues = null;
    if (opts.mode !== 'interpolant') {
      // Sample only the selected tracks through the mixer (the whole clip still plays).
      const sub = clip.tracks.map((track, j) => (selected[j] ? timesPerTrack[j] : []));
      mixerValues = sampleMixer(root, clip, sub);
    }
    const tracks = [];
    clip.tracks.forEach((track, j) => {
      if (!selected[j]) return;
      const info = trackInfo.get(track) || {};
      const nodeObject = info.nodeObject;
      const node = info.node ?? (nodeObject ? nodeIndexOf(nodeObject, parser) : null);
      const entry = {
        name: track.name,
        node,
        nodeName: node !== null && json.nodes[node] ? (json.nodes[node].name ?? null) : null,
        channel: info.channel ?? null,
        sampler: info.sampler ?? null,
        path: info.path ?? null,
        property: THREE.PropertyBinding.parseTrackName(track.name).propertyName,
        interpolation: info.interpolation ?? null,
        itemSize: null,
        keyTimes: Array.from(track.times),
        times: timesPerTrack[j],
      };
      if (opts.mode !== 'mixer') {
        entry.values = sampleInterpolant(track, timesPerTrack[j]);
      }
      if (mixerValues) {
        if (opts.mode === 'mixer') entry.values = mixerValues[j];
        else entry.mixerValues = mixerValues[j];
      }
      entry.itemSize = track.createInterpolant().valueSize;
      tracks.push(entry);
    });
    return { index, name: clip.name, duration: clip.duration, tracks };
  });

  const result = { file: opts.file, mode: opts.mode, threeRevision: THREE.REVISION, clips };
  process.stdout.write(JSON.stringify(result) + '\n');
}

try {
  await main(process.argv.slice(2));
} catch (err) {
  if (err instanceof UsageError) {
    process.stderr.write(`usage error: ${err.message}\n`);
    process.exitCode = 2;
  } else if (err instanceof RefusedError) {
    process.stderr.write(`${err.message}\n`);
    process.exitCode = 3;
  } else {
    process.stderr.write(`${err && err.stack ? err.stack : err}\n`);
    process.exitCode = 1;
  }
}
