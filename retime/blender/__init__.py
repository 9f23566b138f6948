"""retime's Blender add-on: import glTF 2.0 with its CUBICSPLINE tangents.

Blender's glTF importer keeps the key values of a CUBICSPLINE sampler and replaces the file's
tangents by AUTO handles, so such a file plays in Blender with Blender's curve, not the
file's. The add-on adds File > Import > "glTF 2.0 with tangents (retime)", which runs that
importer and then gives every imported key FREE handles from the file's tangents
(``addon.py``). ``docs/blender.md`` in the repository says how to build and install it.

These files are loaded by Blender, never by the rest of retime. Outside Blender (``python -m
retime.blender``, which builds the installable zip) nothing here imports ``bpy``.
"""

bl_info = {
    "name": "retime: glTF import with tangents",
    "author": "retime",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "File > Import > glTF 2.0 with tangents (retime)",
    "description": "Import glTF 2.0 keeping CUBICSPLINE tangents as Bezier handles",
    "category": "Import-Export",
}

try:
    import bpy  # noqa: F401 - present inside Blender only
except ImportError:  # the builder, run by a plain Python
    pass
else:
    from .addon import glTF2ImportUserExtension, import_gltf, register, unregister

    __all__ = ["glTF2ImportUserExtension", "import_gltf", "register", "unregister"]
