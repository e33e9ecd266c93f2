"""The code blocks of a Markdown page and the ``railmr`` command lines in them (for the tests
that hold the README and the docs to the code)."""

from __future__ import annotations

import re
import shlex


def code_blocks(text: str, lang: str) -> list[str]:
    """The contents of the fenced ``lang`` blocks of ``text``, in order."""
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.M | re.S)


def railmr_commands(text: str) -> list[list[str]]:
    """Every ``railmr …`` command of the sh blocks of ``text``, as argv after ``railmr``
    (continuations joined, comments dropped, ``&&`` chains split)."""
    out = []
    for block in code_blocks(text, "sh"):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("#")[0].split("&&"):
                argv = shlex.split(part)
                if argv and argv[0].endswith("railmr"):
                    out.append(argv[1:])
    return out
