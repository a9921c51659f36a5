"""What Blender shows of a lat-long environment map, for tests/environment_map.rs.

usage: python3 environment.py MAP.exr OUT.json DIRECTION...   (DIRECTION: x,y,z in glTF's Y-up world)

Sets the map as the world's Environment Texture (closest texel), renders a 2x2 Cycles image of a
0.5-degree camera at the origin looking along each direction (converted as Blender's glTF
importer converts: (x, y, z) -> (x, -z, y)), and writes the mean colour of each render.
"""
import json
import math
import sys

import bpy
import mathutils
import numpy as np

map_path, out_path, *directions = sys.argv[1:]
scene = bpy.context.scene
for o in list(scene.objects):
    bpy.data.objects.remove(o)
world = bpy.data.worlds.new("environment")
scene.world = world
world.use_nodes = True
nodes = world.node_tree
env = nodes.nodes.new("ShaderNodeTexEnvironment")
env.image = bpy.data.images.load(map_path)
env.interpolation = "Closest"
nodes.links.new(env.outputs["Color"], nodes.nodes["Background"].inputs["Color"])
camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
camera.data.angle = math.radians(0.5)
scene.collection.objects.link(camera)
scene.camera = camera
scene.render.engine = "CYCLES"
scene.cycles.samples = 1
scene.cycles.device = "CPU"
scene.cycles.filter_width = 0.01
scene.render.resolution_x = scene.render.resolution_y = 2
scene.render.resolution_percentage = 100
scene.render.image_settings.file_format = "OPEN_EXR"
out = {}
for d in directions:
    x, y, z = (float(v) for v in d.split(","))
    b = mathutils.Vector((x, -z, y)).normalized()
    camera.rotation_euler = b.to_track_quat("-Z", "Y").to_euler()
    scene.render.filepath = out_path + ".render.exr"
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath)
    mean = np.array(image.pixels[:]).reshape(-1, 4)[:, :3].mean(0)
    out[d] = [float(v) for v in mean]
    bpy.data.images.remove(image)
with open(out_path, "w") as f:
    json.dump(out, f)
