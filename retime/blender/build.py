"""Build the installable zip of the Blender add-on (standard library only).

One zip that both of Blender's install mechanisms accept (checked with Blender 4.5 and 5.0):

* as an extension (Blender 4.2 and later: Preferences > Get Extensions > Install from Disk,
  ``bpy.ops.extensions.package_install_files``), which reads ``blender_manifest.toml`` from
  the zip's root or from its single top-level folder;
* as a legacy add-on (Preferences > Add-ons > Install from Disk,
  ``bpy.ops.preferences.addon_install``), which extracts the zip into the add-ons folder and
  needs the package in a folder (``__init__.py`` at the zip's root is refused) with
  ``bl_info``.

So the zip holds one folder, :data:`PACKAGE`, with the add-on's modules and the manifest.
Entries are sorted and dated :data:`EPOCH`, so the same sources give the same bytes.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path

from .._version import __version__

HERE = Path(__file__).resolve().parent
#: The add-on's id in Blender (module name, extension id, folder in the zip).
PACKAGE = "retime_blender"
#: The modules Blender loads; the builder and its entry point stay out of the zip.
MODULES = ("__init__.py", "addon.py", "gltf_samplers.py", "handles.py")
EPOCH = (1980, 1, 1, 0, 0, 0)

MANIFEST = f"""\
schema_version = "1.0.0"
id = "{PACKAGE}"
version = "{__version__}"
name = "retime: glTF import with tangents"
tagline = "Import glTF 2.0 keeping its CUBICSPLINE tangents"
maintainer = "retime"
type = "add-on"
blender_version_min = "4.2.0"
license = ["SPDX:MIT"]
tags = ["Import-Export", "Animation"]
"""


def build(output: str | os.PathLike[str]) -> Path:
    """Write the add-on zip to ``output`` (atomically: a failed build leaves nothing)."""
    output = Path(output)
    entries = {f"{PACKAGE}/{name}": (HERE / name).read_bytes() for name in MODULES}
    entries[f"{PACKAGE}/blender_manifest.toml"] = MANIFEST.encode()
    fd, tmp = tempfile.mkstemp(prefix=f".{output.name}.", dir=output.parent or ".")
    try:
        with os.fdopen(fd, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            for name in sorted(entries):
                info = zipfile.ZipInfo(name, EPOCH)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, entries[name])
        os.replace(tmp, output)
    except BaseException:
        os.unlink(tmp)
        raise
    return output
