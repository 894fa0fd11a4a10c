"""The one bpy-side package: converts between engine data and Blender data.

Modules: ``armature`` (Skeleton -> armature), ``actions`` (Motion -> slotted Action),
``library_store`` (the action library kept in the .blend), ``compat`` (4.5/5.0 differences);
``court``/``grease_pencil`` (tactics board) and ``characters``/``nla``/``ball``/``render``
(plays) are owned by other helpers. Nothing here is imported by the engine.
"""
