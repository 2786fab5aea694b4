"""``tooluse skills list``: the local store's skills with their status, without typer or pydantic.

The listing reads the store's rows (name, version, id, author, time stored, the quarantine mark)
and the namespace indexes the store holds; each index's signature is checked again against the
keys trusted here (:func:`~.index.held_indexes`), since its yanks decide the ``yanked`` status.
The skills' own envelopes are not opened: their signatures, schemas and content hashes were
checked when they were stored and are checked again by every command that uses a skill (``show``,
``export``, ``pull``, serving). So this module loads cryptography but neither the document models
(pydantic, numpy) nor typer: the command line calls :func:`answer` straight from its manifest
(``light`` in ``plugins/manifest.py``), and ``tooluse skills list`` in typer calls :func:`run`.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from .client import trusted_keys
from .identity import load_identity
from .index import held_indexes, yanked_ids
from .store import Store, StoredSkill
from .trust import Trust


def status(row: StoredSkill, trust: Trust, yanked: dict[str, str]) -> str:
    """``quarantined``, ``untrusted`` (its author is not trusted here), ``yanked`` or ``ok``."""
    if row.quarantined:
        return "quarantined"
    if row.author not in trust:
        return "untrusted"
    if row.id in yanked:
        return "yanked"
    return "ok"


def collect() -> dict[str, Any]:
    """Everything the listing prints, read in one store transaction: the rows, the trust, the
    yanks of the held indexes, the count of skills in the format before DSSE."""
    with Store() as store:
        rows = store.list()
        trust = trusted_keys(store, load_identity())
        yanked = yanked_ids(held_indexes(store, trust))
        legacy = store.legacy_count()
    return {"rows": rows, "trust": trust, "yanked": yanked, "legacy": legacy}


def _echo(text: str, err: bool = False) -> None:
    stream = sys.stderr if err else sys.stdout
    stream.write(text + "\n")
    stream.flush()


def show(found: dict[str, Any], as_json: bool) -> None:
    """Print the listing: a table of tab-separated lines, or one JSON object ``tooluse.skill-list/1``."""
    rows, trust, yanked = found["rows"], found["trust"], found["yanked"]
    if as_json:  # one object, like `tooluse plugins --json` and `tooluse robots --json`; empty list when empty
        _echo(json.dumps({"format": "tooluse.skill-list/1", "skills": [
            {"name": r.name, "version": r.version, "id": r.id, "author": r.author, "stored_at": r.stored_at,
             "status": status(r, trust, yanked), "reason": yanked.get(r.id) or r.quarantined or None} for r in rows]}))
    else:
        for r in rows:
            _echo(f"{r.name}\t{r.version}\t{r.id[:19]}\t{r.author[:20]}\t{status(r, trust, yanked)}\t{r.stored_at}")
    if found["legacy"]:
        _echo(f"{found['legacy']} skill(s) in the format before DSSE are kept but not served; re-sign them with "
              "`tooluse skills push`", err=True)
    if not rows and not as_json:
        _echo("no skills stored", err=True)


def run(as_json: bool) -> None:
    """``tooluse skills list [--json]``."""
    show(collect(), as_json)


def answer(args: list[str]) -> int | None:
    """``tooluse skills list`` answered before typer loads (``args`` after ``skills list``): the exit
    code, or None when this cannot answer (other arguments, or any error: typer's command then runs
    and reports it its way; nothing was printed)."""
    if args not in ([], ["--json"]):
        return None
    try:
        found = collect()
    except Exception:
        return None
    show(found, bool(args))
    return 0
