"""What pose.py and silhouette.py share: a glTF file imported by Blender's own importer, and
its meshes as Blender evaluates them (skins and shape keys applied) at a time, in glTF's world
coordinates (glTF (x, y, z) is Blender (x, -z, y)). Needs PyPI `bpy`."""
import bpy


def import_file(path):
    """Imports `path` into an empty scene; returns (scene, fps)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    scene = bpy.context.scene
    return scene, scene.render.fps / scene.render.fps_base


def posed_meshes(scene, fps, t):
    """Every mesh object's evaluated (vertices, polygons) at `t` seconds (frame t × fps: where
    the importer keys the animation), vertices as (x, y, z) tuples in glTF's coordinates."""
    frame = float(t) * fps
    scene.frame_set(int(frame), subframe=frame - int(frame))
    depsgraph = bpy.context.evaluated_depsgraph_get()
    # The importer draws bones with a mesh of its own (an icosphere): not the file's.
    shapes = {b.custom_shape.name for o in scene.objects if o.type == "ARMATURE"
              for b in o.pose.bones if b.custom_shape is not None}
    for obj in scene.objects:
        if obj.type != "MESH" or obj.name in shapes:
            continue
        ev = obj.evaluated_get(depsgraph)
        mesh = ev.to_mesh()
        m = ev.matrix_world
        verts = [(w.x, w.z, -w.y) for w in (m @ v.co for v in mesh.vertices)]
        polys = [list(p.vertices) for p in mesh.polygons]
        ev.to_mesh_clear()
        yield verts, polys
