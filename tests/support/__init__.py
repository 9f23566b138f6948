"""Helpers of the test suite (no tests here).

- ``gltf_builder``: the one glTF builder (numpy and the standard library only), also used by
  ``fixtures/made/make_fixtures.py`` and ``benchmarks/generate.py``;
- ``gltf_decode``: an independent glTF decoder (pygltflib and numpy, never retime's reader);
- ``gltf_expect``: what a smoothed glTF output must satisfy against its input;
- ``gltf_synthetic``: small synthetic glTF files; ``gltf_factory``: channels added to a
  made fixture;
- ``gltf_corpus``: the smoothed outputs the glTF tests share, built once per session;
- ``node_tools``: the Khronos validator and three.js in Node; ``usd_support``: USD helpers;
  ``cli``: running the ``retime`` console script;
- ``blender``: Blender's Python module in an interpreter of its own, importing outputs and
  checking what it plays (``assert_plays``).
"""
