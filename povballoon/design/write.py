"""The designed storyboard as text: the target's own file with one balloon's keyframes and
tracks replaced, everything else as the user wrote it.

Like the editor's documents (``editor/document.py``), the text is spliced at the
marks of PyYAML's node graph rather than re-serialised, so comments, key order,
flow or block style and every untouched number stay byte for byte: the
balloon's ``keyframes`` node is replaced by the designed keyframes (one flow
mapping a line where the original was a block sequence), the timeline items
acting on the balloon are removed, one ``inflate`` track over all frames is
appended, and a header comment says how the file was made.
"""

from __future__ import annotations

import numpy as np
import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from ..errors import EditError
from ..storyboard.model import Keyframe, Storyboard

_COMPOSER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: decimals written for the designed coordinates: 1e-5 storyboard units
DECIMALS = 5


def number(value: float) -> str:
    text = f"{float(value):.{DECIMALS}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "", "-") else text


def _values(values: np.ndarray) -> str:
    values = np.asarray(values, dtype=np.float64).ravel()
    if np.all(values == values[0]):
        return number(values[0])
    return "[" + ", ".join(number(v) for v in values) + "]"


def keyframe_text(kf: Keyframe) -> str:
    """One keyframe as a YAML flow mapping (moduli and thickness only where not default)."""
    parts = [f"at: {number(kf.at)}"]
    if kf.pole:
        parts.append("pole: true")
    else:
        parts.append("points: [" + ", ".join(f"[{number(x)}, {number(y)}]" for x, y in kf.points) + "]")
    moduli = np.asarray(kf.moduli, dtype=np.float64)
    if not np.all(moduli == 1.0):
        parts.append(f"moduli: {_values(moduli)}")
    if kf.thickness is not None:
        parts.append(f"thickness: {_values(kf.thickness)}")
    return "{" + ", ".join(parts) + "}"


def _child(node: yaml.Node, key) -> yaml.Node | None:
    if isinstance(node, MappingNode) and isinstance(key, str):
        for k, v in node.value:
            if isinstance(k, ScalarNode) and k.value == key:
                return v
        return None
    if isinstance(node, SequenceNode) and isinstance(key, int) and 0 <= key < len(node.value):
        return node.value[key]
    return None


def _line_start(text: str, index: int) -> int:
    return text.rfind("\n", 0, index) + 1


def _line_end(text: str, mark: yaml.Mark) -> int:
    """Just past the line a node ends on (a block node's end mark may already sit at the
    start of the following line)."""
    if mark.column == 0:
        return mark.index
    nl = text.find("\n", mark.index)
    return len(text) if nl < 0 else nl + 1


def _dash(text: str, item: yaml.Node) -> int:
    return text.rfind("-", 0, item.start_mark.index)


def designed_text(text: str, storyboard: Storyboard, balloon_index: int, keyframes: tuple[Keyframe, ...],
                  ratio: float, header: list[str]) -> str:
    """``text`` (the target storyboard, validated as ``storyboard``) with balloon
    ``balloon_index``'s keyframes replaced by ``keyframes``, its tracks by one inflate
    track ``volume: [1, ratio]`` over every frame, and ``header`` (comment lines,
    without the '#') on top."""
    root = yaml.compose(text, Loader=_COMPOSER)
    balloon = storyboard.balloons[balloon_index]
    node = _child(_child(_child(root, "balloons"), balloon_index), "keyframes")
    if not isinstance(node, SequenceNode):
        raise EditError(f"{balloon.path}.keyframes: not written as a sequence in the text "
                          "(a merge or an alias); write them out to design this balloon")
    splices = []                                   # (start, end, new text), applied from the end
    lines = [keyframe_text(kf) for kf in keyframes]
    if node.flow_style:
        splices.append((node.start_mark.index, node.end_mark.index, "[" + ", ".join(lines) + "]"))
    else:
        first = _dash(text, node.value[0])
        indent = text[_line_start(text, first):first]
        start = _line_start(text, first)
        end = _line_end(text, node.value[-1].end_mark)
        splices.append((start, end, "".join(f"{indent}- {line}\n" for line in lines)))

    frames = storyboard.output.frames
    track = (f"{{balloon: {balloon.id}, action: inflate, frames: [1, {frames}], "
             f"volume: [1, {number(ratio)}], law: linear}}")
    acting = [k for k, t in enumerate(storyboard.timeline) if t.acts_on(balloon.id)]
    timeline = _child(root, "timeline")
    if timeline is None or (isinstance(timeline, ScalarNode) and timeline.value in ("", "null", "~")):
        if timeline is not None:                   # `timeline:` with nothing after it
            raise EditError("timeline: empty in the text; write `timeline: []` or remove the key")
        splices.append((len(text), len(text), ("" if text.endswith("\n") else "\n") + f"timeline:\n  - {track}\n"))
    elif not isinstance(timeline, SequenceNode):
        raise EditError("timeline: not written as a sequence in the text")
    elif timeline.flow_style:
        kept = [text[item.start_mark.index:item.end_mark.index]
                for k, item in enumerate(timeline.value) if k not in acting]
        splices.append((timeline.start_mark.index, timeline.end_mark.index, "[" + ", ".join(kept + [track]) + "]"))
    else:
        items = timeline.value
        first = _dash(text, items[0])
        indent = text[_line_start(text, first):first]
        for k in acting:
            start = _line_start(text, _dash(text, items[k]))
            end = (_line_start(text, _dash(text, items[k + 1])) if k + 1 < len(items)
                   else _line_end(text, items[k].end_mark))
            splices.append((start, end, ""))
        at = _line_end(text, items[-1].end_mark)
        splices.append((at, at, f"{indent}- {track}\n"))

    for start, end, new in sorted(splices, key=lambda s: (s[0], s[1]), reverse=True):
        text = text[:start] + new + text[end:]
    return "".join(f"# {line}\n" if line else "#\n" for line in header) + text
