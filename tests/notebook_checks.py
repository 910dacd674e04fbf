"""What a reader should not see in an executed notebook (the checks of the tests on the
notebooks :mod:`cpbo_lite.executed` cleans): stderr, tracebacks, trailing object reprs,
absolute paths."""

from __future__ import annotations

import re

import nbformat

from cpbo_lite.config import repo_root

#: An absolute POSIX path into a system or user folder, not preceded by a word character
#: (so units such as EUR/kWh and K/h are not paths).
ABSOLUTE_PATH = re.compile(r"(?<![\w.~])/(?:home|root|tmp|work|usr|opt|var|srv|mnt|Users)/\S")
# a repr that ends a cell by accident: a path object or an object at a memory address
_TRAILING_REPR = re.compile(
    r"^(?:Posix|Windows|Pure\w*)?Path\(|<[\w.]+ (?:object )?at 0x[0-9a-f]+>"
)


def _texts(output: nbformat.NotebookNode) -> list[str]:
    if output.output_type == "stream":
        return [output.text]
    if output.output_type == "error":
        return ["\n".join(output.get("traceback", []))]
    data = output.get("data", {})
    return [v for k, v in data.items() if k.startswith("text/") and isinstance(v, str)]


def problems(nb: nbformat.NotebookNode, name: str = "notebook") -> list[str]:
    """What a reader should not see in the executed notebook ``nb`` (``name`` in the
    messages), one message per finding."""
    found = []
    root = str(repo_root())
    for key, value in nb.metadata.get("papermill", {}).items():
        if isinstance(value, str) and (root in value or ABSOLUTE_PATH.search(value)):
            found.append(f"{name}: an absolute path in papermill's {key} {value!r}")
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        where = f"{name}, cell {i}"
        for o in cell.outputs:
            if o.output_type == "error":
                found.append(f"{where}: a traceback ({o.ename}: {o.evalue})")
            if o.output_type == "stream" and o.name == "stderr":
                found.append(f"{where}: stderr output {o.text[:60]!r}")
            if o.output_type == "execute_result":
                text = o.get("data", {}).get("text/plain", "")
                if _TRAILING_REPR.search(text):
                    found.append(f"{where}: a trailing repr {text[:60]!r}")
            for text in _texts(o):
                if "Traceback (most recent call last)" in text:
                    found.append(f"{where}: a traceback in the output text")
                m = ABSOLUTE_PATH.search(text)
                if root in text or m:
                    found.append(f"{where}: an absolute path "
                                 f"{text[max(0, (m.start() if m else text.find(root)) - 10):][:70]!r}")  # fmt: skip
    return found
