"""Blender's own Cryptomatte compositor node extracting a matte from raytree's EXR.

    python3 cryptomatte.py IMAGE.exr LAYER NAME WIDTH HEIGHT OUT.exr

Runs with Blender's Python module (PyPI `bpy`): the Image node reads IMAGE.exr, a Cryptomatte
node (source: image, layer LAYER, matte id NAME) picks the matte, which the compositor renders
into OUT.exr (RGBA, float). Used by tests/cryptomatte_output.rs; it skips when `bpy` is absent.
"""

import sys

import bpy

exr, layer, name, width, height, out = sys.argv[1:7]
scene = bpy.context.scene
for ob in list(scene.objects):
    bpy.data.objects.remove(ob)
image = bpy.data.images.load(exr)
tree = bpy.data.node_groups.new("raytree check", "CompositorNodeTree")
scene.compositing_node_group = tree
source = tree.nodes.new("CompositorNodeImage")
source.image = image
matte = tree.nodes.new("CompositorNodeCryptomatteV2")
matte.source = "IMAGE"
matte.image = image
matte.layer_name = layer
matte.matte_id = name
output = tree.nodes.new("NodeGroupOutput")
tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
tree.links.new(source.outputs["Combined"], matte.inputs[0])
tree.links.new(matte.outputs["Matte"], output.inputs[0])
camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(camera)
scene.camera = camera
scene.render.engine = "BLENDER_WORKBENCH"
scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
scene.render.resolution_percentage = 100
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_depth = "32"
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
