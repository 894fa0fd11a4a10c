"""Where every file of a library came from: rows of the nearest ``PROVENANCE.tsv``.

A library records one row per file it was built from (BVH takes and label files), taken from
the ``PROVENANCE.tsv`` (and ``SHA256SUMS``) of the shared mocap layout when there is one, else
a row with the file's size and SHA-256. ``write_provenance`` writes them beside a shipped
library together with the matching licence texts.
"""

from __future__ import annotations

import csv
import hashlib
from pathlib import Path

from .clips import ActionLibrary


def find_provenance_table(folder: Path) -> tuple[Path, dict[str, dict]] | None:
    """The nearest ``PROVENANCE.tsv`` at or above ``folder``: (its folder, rows by local path)."""
    for base in [folder, *list(folder.resolve().parents)[:3]]:
        table = base / "PROVENANCE.tsv"
        if table.is_file():
            with table.open(newline="", encoding="utf-8") as handle:
                rows = {row["local_path"]: dict(row)
                        for row in csv.DictReader(handle, delimiter="\t") if row.get("local_path")}
            sums = base / "SHA256SUMS"
            if sums.is_file():
                for line in sums.read_text(encoding="utf-8").splitlines():
                    digest, _, name = line.strip().partition("  ")
                    name = name[2:] if name.startswith("./") else name
                    if name in rows:
                        rows[name]["sha256"] = digest
            return base.resolve(), rows
    return None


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
