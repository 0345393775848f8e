"""A UsdShade shader's inputs as DCCs connect them: through node graphs and a material's interface
inputs (Houdini, Maya, Blender, Omniverse), to a value or another shader's output."""

from __future__ import annotations

from pxr import Usd, UsdShade


def is_output(attr: Usd.Attribute) -> bool:
    return UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output


def producer(shader: UsdShade.Shader, name: str) -> Usd.Attribute | None:
    """What gives a shader input its value, through node graphs and the material's interface
    inputs (as Houdini, Maya and Blender connect them): a shader's output, or the input whose
    authored value it takes; None when nothing is authored."""
    i = shader.GetInput(name)
    if not i:
        return None
    if not i.HasConnectedSource():  # most inputs: their own value (a third of the cost)
        attr = i.GetAttr()
        return attr if attr.HasAuthoredValue() else None
    for attr in i.GetValueProducingAttributes():
        if is_output(attr) or attr.HasAuthoredValue():
            return attr
    return None


def input_value(shader: UsdShade.Shader, name: str):
    """A shader input's value through its connections; None when a shader's output gives it or
    nothing is authored."""
    attr = producer(shader, name)
    return None if attr is None or is_output(attr) else attr.Get()


def input_shader(
    shader: UsdShade.Shader, name: str, *ids: str
) -> tuple[UsdShade.Shader, str] | tuple[None, None]:
    """(the shader whose output gives a shader input its value, its id) when its id is one of
    ``ids``, else (None, None)."""
    attr = producer(shader, name)
    if attr is None or not is_output(attr):
        return None, None
    source = UsdShade.Shader(attr.GetPrim())
    kind = source.GetIdAttr().Get()
    return (source, kind) if kind in ids else (None, None)
