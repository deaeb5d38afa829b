"""Did-you-mean hints for the error messages of every input the project reads (scenario
files, pipe specs, design configs, component and port names)."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


def did_you_mean(name: str, candidates: Iterable[str], what: str = "name", *, n: int = 3,
                 list_when_none: bool = True) -> str:
    """' (did you mean 'x'?)'; when nothing is close, the valid names (or '' if
    list_when_none is False)."""
    options = sorted(set(candidates))
    close = difflib.get_close_matches(name, options, n=n, cutoff=0.6)
    if close:
        return " (did you mean " + " or ".join(f"'{c}'" for c in close) + "?)"
    if not list_when_none:
        return ""
    if not options:
        return f" (there is no {what})"
    shown = ", ".join(f"'{c}'" for c in options[:12])
    more = f", ... ({len(options)} in all)" if len(options) > 12 else ""
    plural = what[:-1] + "ies" if what.endswith("y") and what[-2:-1] not in "aeiou" else what + "s"
    return f" (valid {plural}: {shown}{more})"
