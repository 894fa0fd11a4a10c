"""Where every file of a library came from: rows of the nearest ``PROVENANCE.tsv``.

A library records one row per file it was built from (BVH takes and label files), taken from
the ``PROVENANCE.tsv`` (and ``SHA256SUMS``) of the shared mocap layout when there is one, else
a row with the file's size and SHA-256. ``write_provenance`` writes them beside a shipped
library together with the matching licence texts.
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Mapping
from pathlib import Path

from .clips import ActionLibrary


def find_provenance_table(folder: Path) -> tuple[Path, Mapping[str, dict]] | None:
    """The nearest ``PROVENANCE.tsv`` at or above ``folder``: (its folder, rows by local path,
    each with the ``sha256`` of ``SHA256SUMS`` when listed there)."""
    for base in [folder, *list(folder.resolve().parents)[:3]]:
        table = base / "PROVENANCE.tsv"
        if table.is_file():
            rows = _read_table(table)
            sums = base / "SHA256SUMS"
            if sums.is_file():
                digests = {}
                for line in sums.read_text(encoding="utf-8").splitlines():
                    digest, _, name = line.strip().partition("  ")
                    digests[name[2:] if name.startswith("./") else name] = digest
                rows.digests = digests
            return base.resolve(), rows
    return None


class _Rows(Mapping):
    """A ``PROVENANCE.tsv`` by local path, each row parsed when asked for (a library uses a
    few of the shared table's hundreds of rows): ``csv.DictReader`` rows, ``sha256`` merged."""

    def __init__(self, fields: list[str], lines: dict[str, str] | None = None,
                 parsed: dict[str, dict] | None = None) -> None:
        self.fields, self.lines, self.parsed = fields, lines or {}, parsed or {}
        self.digests: dict[str, str] = {}

    def __getitem__(self, name: str) -> dict:
        row = self.parsed.get(name)
        if row is None:
            row = self.parsed[name] = _split_row(self.fields, self.lines[name])
        if name in self.digests:
            row["sha256"] = self.digests[name]
        return row

    def __iter__(self):
        return iter({**self.parsed, **self.lines})

    def __len__(self) -> int:
        return len({**self.parsed, **self.lines})


def _split_row(fields: list[str], line: str) -> dict:
    """One tab-separated line as ``csv.DictReader`` makes it (missing fields None, extra
    fields in a list under None)."""
    values = line.split("\t")
    row = dict(zip(fields, values))
    if len(values) < len(fields):
        row.update(dict.fromkeys(fields[len(values):]))
    elif len(values) > len(fields):
        row[None] = values[len(fields):]
    return row


def _read_table(table: Path) -> _Rows:
    """Rows of a ``PROVENANCE.tsv`` by local path (``csv.DictReader`` with tabs; a plain
    table, without quotes or carriage returns, is split directly: the same rows, faster)."""
    text = table.read_text(encoding="utf-8")
    if '"' in text or "\r" in text or not text:
        with table.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle, delimiter="\t")
            parsed = {row["local_path"]: dict(row) for row in reader if row.get("local_path")}
            return _Rows(list(reader.fieldnames or []), parsed=parsed)
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()
    fields = lines[0].split("\t")
    if "local_path" not in fields:
        return _Rows(fields)
    column = fields.index("local_path")
    by_path: dict[str, str] = {}
    for line in lines[1:]:
        values = line.split("\t", column + 1)          # values[column]: the field itself
        if line and len(values) > column and values[column]:   # (DictReader skips blanks)
            by_path[values[column]] = line
    return _Rows(fields, by_path)


class ProvenanceRecorder:
    """Provenance rows for every file a library was built from."""

    def __init__(self) -> None:
        self._tables: dict[Path, tuple[Path, dict[str, dict]] | None] = {}
        self._folders: dict[Path, Path] = {}          # folder as given -> resolved
        self._names: dict[Path, str] = {}
        self.rows: dict[str, dict] = {}

    def _table(self, folder: Path):
        key = self._folders.get(folder)
        if key is None:
            key = self._folders[folder] = folder.resolve()
        if key not in self._tables:
            self._tables[key] = find_provenance_table(folder)
        return self._tables[key]

    def name(self, path: Path) -> str:
        """Stable name of a source file: its provenance path, else ``<folder>/<file>``."""
        found = self._names.get(path)
        if found is None:
            found = self._names[path] = self._name(path)
        return found

    def _name(self, path: Path) -> str:
        found = self._table(path.parent)
        if found is not None:
            base, _rows = found
            try:
                return path.resolve().relative_to(base).as_posix()
            except ValueError:
                pass
        return f"{path.parent.name}/{path.name}"

    def add(self, path: Path) -> str:
        name = self.name(path)
        if name in self.rows:
            return name
        found = self._table(path.parent)
        row = found[1].get(name) if found is not None else None
        if row is None:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            row = {"local_path": name, "repo": "", "commit": "", "repo_path": "",
                   "bytes": str(path.stat().st_size), "license": "unknown (not in a PROVENANCE.tsv)",
                   "sha256": digest}
        self.rows[name] = dict(row)
        return name


PROVENANCE_COLUMNS = ("local_path", "repo", "commit", "repo_path", "bytes", "license", "sha256")


def write_provenance(library: ActionLibrary, folder: Path,
                     licence_dirs: list[Path] | None = None) -> list[Path]:
    """Write ``PROVENANCE.tsv`` (one row per file the library was built from) into ``folder``
    and copy the licence texts of the rows' repositories from ``licence_dirs`` into
    ``folder/LICENSES``. Returns the files written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    table = folder / "PROVENANCE.tsv"
    lines = ["\t".join(PROVENANCE_COLUMNS)]
    for row in library.provenance:
        lines.append("\t".join(str(row.get(c, "")).replace("\t", " ") for c in PROVENANCE_COLUMNS))
    table.write_text("\n".join(lines) + "\n", encoding="utf-8")
    written = [table]
    repos = {str(row.get("repo", "")).replace("/", "_") for row in library.provenance} - {""}
    needs_cmu = any("CMU" in str(row.get("license", "")) for row in library.provenance)
    for licence_dir in licence_dirs or []:
        for text in sorted(Path(licence_dir).glob("*.txt")):
            if any(text.name.startswith(repo) for repo in repos) or (
                    needs_cmu and text.name.startswith("CMU")):
                target = folder / "LICENSES" / text.name
                target.parent.mkdir(exist_ok=True)
                target.write_bytes(text.read_bytes())
                written.append(target)
    return written
