"""The avatar layer in the scene's compositor, added on request and never in place of the
artist's own nodes: an Alpha Over goes between whatever fed the output and the output, with
the layer image (avatar_layer.py) as its foreground. Blender 5 keeps the compositor in a node
group with a Group Output; earlier versions in scene.node_tree with a Composite node."""
import bpy

_NODE_GROUPS = bpy.app.version >= (5, 0, 0)


def _tree(scene):
    """The scene's compositing node tree, made (render layers to the output) when it has none."""
    if _NODE_GROUPS:
        tree = scene.compositing_node_group
        if tree is None:
            tree = bpy.data.node_groups.new(f"{scene.name} compositing", "CompositorNodeTree")
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
            layers, output = tree.nodes.new("CompositorNodeRLayers"), tree.nodes.new("NodeGroupOutput")
            output.location = (400, 0)
            tree.links.new(layers.outputs["Image"], output.inputs[0])
            scene.compositing_node_group = tree
        return tree
    scene.use_nodes = True
    return scene.node_tree


def _output(tree):
    kind = "GROUP_OUTPUT" if _NODE_GROUPS else "COMPOSITE"
    nodes = [n for n in tree.nodes if n.type == kind]
    active = [n for n in nodes if getattr(n, "is_active_output", False)]
    if not nodes:
        node = tree.nodes.new("NodeGroupOutput" if _NODE_GROUPS else "CompositorNodeComposite")
        if _NODE_GROUPS and not tree.interface.items_tree:
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        return node
    return (active or nodes)[0]


def layer_node(tree, image):
    """The image node showing `image` in the tree, if any."""
    return next((n for n in tree.nodes if n.type == "IMAGE" and n.image == image), None)


def add_layer(scene, image) -> bool:
    """Lays `image` over what reaches the compositor's output; False when it is there already."""
    tree = _tree(scene)
    if layer_node(tree, image) is not None:
        return False
    output = _output(tree)
    target = output.inputs[0]
    source = target.links[0].from_socket if target.is_linked else None
    if source is None:
        layers = next((n for n in tree.nodes if n.type == "R_LAYERS"), None) or tree.nodes.new("CompositorNodeRLayers")
        source = layers.outputs["Image"]
    over = tree.nodes.new("CompositorNodeAlphaOver")
    over.label = "Drape avatars over the render"
    picture = tree.nodes.new("CompositorNodeImage")
    picture.image = image
    picture.label = "Drape avatars"
    over.location = (output.location.x - 200, output.location.y)
    output.location.x += 100
    picture.location = (over.location.x - 250, over.location.y - 200)
    names = [s.name for s in over.inputs]
    background, foreground = ((over.inputs["Background"], over.inputs["Foreground"]) if "Foreground" in names
                              else (over.inputs[1], over.inputs[2]))
    tree.links.new(source, background)
    tree.links.new(picture.outputs["Image"], foreground)
    tree.links.new(over.outputs[0], target)
    return True
