"""The build cache: content-addressed files and one entry per (asset, stage) key.

``objects/ab/<digest>`` holds every file a stage wrote, named by the BLAKE3 of its bytes;
``entries/ab/<key>.json`` says which files (relative to the asset's output folder) the stage with
that key wrote or removed. Every write is a temporary file in ``tmp/`` renamed into place, objects
before the entries naming them, so concurrent writers (other processes, other machines over a
network file system) can only race to write the same bytes, and a killed writer leaves no entry.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import stat
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import blake3

CHUNK = 1 << 22
MANIFEST = ".suture-build.json"  # in each asset's output folder: what the last build put there


def digest_bytes(data: bytes) -> str:
    return blake3.blake3(data).hexdigest()


def digest_file(path: Path) -> str:
    """BLAKE3 of a file's bytes."""
    h = blake3.blake3()
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK):
            h.update(chunk)
    return h.hexdigest()


def digest_json(value) -> str:
    """BLAKE3 of ``value`` as canonical JSON."""
    return digest_bytes(json.dumps(value, sort_keys=True, separators=(",", ":")).encode())


@dataclass(frozen=True)
class Entry:
    """What one stage did to an asset's output folder."""

    status: str  # ran or skipped (the stage had nothing to do for this asset)
    files: dict = field(default_factory=dict)  # relative path: object digest, or {"texture": i}
    removed: tuple[str, ...] = ()
    # the source's images (name: digest, ``AssetJob.images``) when it made files of them: ingest's
    # packed and decoded textures, which a replay must not bring back for other images (the key
    # holds the images' names only: the images ingest copies are read again on replay)
    made_from: dict = field(default_factory=dict)

    def replays(self, images: dict | None) -> bool:
        """Whether it is what the stage would make of an asset with these images."""
        return not self.made_from or images is None or self.made_from == images


class Cache:
    """A cache folder (created on first write).

    With ``deferred``, each write's bytes go to its temporary file at once, and a thread of this
    process makes them durable (fsync) and renames them into place, in the order they were
    written (objects before the entries naming them), while the caller goes on: a stage's
    fsyncs overlap the next stage's work instead of stopping the worker (``flush`` waits for
    them all; ``get`` and ``has`` of an entry still queued flush first, so this process reads
    what it wrote). A process killed before its thread is done leaves temporary files and no
    entry naming a missing object: the stages whose entries were not renamed run again on the
    next build."""

    def __init__(self, root: Path, deferred: bool = False) -> None:
        self.root = Path(root)
        self._queue: queue.Queue | None = queue.Queue() if deferred else None
        self._thread: threading.Thread | None = None
        self._pending: set[Path] = set()  # targets queued and not yet renamed
        self._error: BaseException | None = None

    def _entry_path(self, key: str) -> Path:
        return self.root / "entries" / key[:2] / f"{key}.json"

    def _object_path(self, digest: str) -> Path:
        return self.root / "objects" / digest[:2] / digest

    def get(self, key: str, images: dict | None = None) -> Entry | None:
        """The entry of ``key``; None when there is none, or when it made files of other images
        than ``images`` (the asset's, ``AssetJob.images``; ``Entry.made_from``)."""
        self._settle(self._entry_path(key))
        try:
            d = json.loads(self._entry_path(key).read_text())
        except (OSError, ValueError):
            return None
        entry = Entry(d["status"], d["files"], tuple(d["removed"]), d.get("made_from", {}))
        return entry if entry.replays(images) else None

    def has(self, key: str, images: dict | None = None) -> bool:
        self._settle(self._entry_path(key))
        if not self._entry_path(key).is_file():
            return False
        return images is None or self.get(key, images) is not None

    def put(self, key: str, entry: Entry) -> None:
        doc = {"status": entry.status, "files": entry.files, "removed": list(entry.removed)}
        if entry.made_from:
            doc["made_from"] = entry.made_from
        text = json.dumps(doc, sort_keys=True, indent=1)
        self._write(self._entry_path(key), lambda f: f.write(text.encode()))

    def put_object(self, path: Path, digest: str) -> None:
        """Stores the file ``path`` whose BLAKE3 is ``digest`` (nothing to do when it is there)."""
        target = self._object_path(digest)
        if target not in self._pending and not target.exists():
            with open(path, "rb") as src:
                self._write(target, lambda f: shutil.copyfileobj(src, f, CHUNK))

    def copy_object(self, digest: str, dst: Path) -> None:
        src = self._object_path(digest)
        if not src.is_file():
            raise FileNotFoundError(f"cache object {digest} is missing from {self.root}")
        shutil.copyfile(src, dst)

    def _write(self, target: Path, fill) -> None:
        """``fill(file)`` into a temporary file, then (now, or by this process's thread when
        deferred) fsync and rename it to ``target``."""
        tmp_dir = self.root / "tmp"
        tmp_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=tmp_dir, prefix=target.name[:16] + ".")
        f = os.fdopen(fd, "wb")
        try:
            fill(f)
            f.flush()
        except BaseException:
            f.close()
            os.unlink(tmp)
            raise
        if self._queue is None:
            self._finish(f, tmp, target)
            return
        if self._thread is None:
            self._thread = threading.Thread(target=self._drain, name="cache-writer", daemon=True)
            self._thread.start()
        self._pending.add(target)
        self._queue.put((f, tmp, target))

    @staticmethod
    def _finish(f, tmp: str, target: Path) -> None:
        try:
            with f:
                os.fsync(f.fileno())
            os.chmod(tmp, 0o644)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp, target)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def _drain(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:  # close
                self._queue.task_done()
                return
            f, tmp, target = item
            try:
                if self._error is None:
                    self._finish(f, tmp, target)
                else:  # after a failed write nothing later is put in place (it may name it)
                    f.close()
                    os.unlink(tmp)
            except BaseException as e:  # noqa: BLE001 - raised by flush, in the writer's thread
                self._error = self._error or e
            finally:
                self._pending.discard(target)
                self._queue.task_done()

    def _settle(self, target: Path) -> None:
        """``flush`` when ``target`` is still to be put in place by this process's thread."""
        if target in self._pending:
            self.flush()

    def flush(self) -> None:
        """Waits until every deferred write is durable and in place; raises the first that failed."""
        if self._queue is not None and self._thread is not None:
            self._queue.join()
            if self._error is not None:
                raise self._error

    def close(self) -> None:
        """``flush``, then ends the writer thread."""
        try:
            self.flush()
        finally:
            if self._thread is not None:
                self._queue.put(None)
                self._thread.join()
                self._thread = None


class Digests:
    """Input files' BLAKE3, remembered in the cache folder by path, size, modification time and
    inode, so a warm build stats its inputs instead of reading them."""

    def __init__(self, cache: Cache) -> None:
        self.cache = cache
        self.path = cache.root / "digests.json"
        try:
            self.known = json.loads(self.path.read_text())
        except (OSError, ValueError):
            self.known = {}
        self.seen: dict[str, list] = {}

    def __call__(self, p: Path) -> str:
        key = str(p)
        if key not in self.seen:
            try:
                st = p.stat()
            except OSError:
                return "missing"
            if not stat.S_ISREG(st.st_mode):
                return "missing"
            stamp = [st.st_size, st.st_mtime_ns, st.st_ino]
            old = self.known.get(key)
            digest = old[3] if old and old[:3] == stamp else digest_file(p)
            self.seen[key] = [*stamp, digest]
        return self.seen[key][3]

    def save(self) -> None:
        """Writes what this build hashed (when it hashed anything new), by rename."""
        merged = self.known | self.seen
        if merged != self.known:
            text = json.dumps(merged, sort_keys=True)
            self.cache._write(self.path, lambda f: f.write(text.encode()))


class Folder:
    """An asset's output folder as a stage sees it, tracked so what each stage changed can be
    recorded (``diff``) or replayed from the cache (``apply``)."""

    def __init__(
        self, root: Path, cache: Cache, textures: tuple[Path, ...] = (), images: dict | None = None
    ) -> None:
        self.root = Path(root)
        self.cache = cache
        self.textures = textures  # the source's images, which ingest copies verbatim
        self.images = images or {}  # their names and digests (``AssetJob.images``)
        self.files: dict[str, tuple[str, int, int]] = {}  # relative path: (digest, size, mtime_ns)

    def _walk(self) -> list[str]:
        out = []
        for dirpath, dirs, names in os.walk(self.root):
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            rel = Path(dirpath).relative_to(self.root)
            out += [(rel / n).as_posix() for n in names if not n.startswith(".")]
        return sorted(out)

    def _record(self, rel: str, digest: str) -> None:
        st = (self.root / rel).stat()
        self.files[rel] = (digest, st.st_size, st.st_mtime_ns)

    def apply(self, entry: Entry) -> None:
        """Replays a cached stage: its files copied in, the ones it removed removed."""
        for rel, obj in sorted(entry.files.items()):
            dst = self.root / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(obj, dict):
                src = self.textures[obj["texture"]]
                shutil.copyfile(src, dst)
                self._record(rel, digest_file(dst))
            else:
                self.cache.copy_object(obj, dst)
                self._record(rel, obj)
        for rel in entry.removed:
            (self.root / rel).unlink(missing_ok=True)
            self.files.pop(rel, None)

    def diff(self, status: str, passthrough: bool = False) -> Entry:
        """What changed since the last ``apply``/``diff``, stored in the cache; with ``passthrough``,
        files identical to a source texture are recorded as that texture (read again on replay)."""
        sources = {(p.name, digest_file(p)): i for i, p in enumerate(self.textures) if p.is_file()} if passthrough else {}  # fmt: skip
        present = self._walk()
        changed = {}
        for rel in present:
            st = (self.root / rel).stat()
            old = self.files.get(rel)
            if old and (old[1], old[2]) == (st.st_size, st.st_mtime_ns):
                continue
            digest = digest_file(self.root / rel)
            self._record(rel, digest)
            if old and old[0] == digest:
                continue
            if (Path(rel).name, digest) in sources:
                changed[rel] = {"texture": sources[Path(rel).name, digest]}
            else:
                self.cache.put_object(self.root / rel, digest)
                changed[rel] = digest
        gone = tuple(sorted(set(self.files) - set(present)))
        for rel in gone:
            del self.files[rel]
        made = passthrough and any(
            isinstance(obj, str) and rel.startswith("asset/textures/")
            for rel, obj in changed.items()
        )
        return Entry(status, changed, gone, dict(self.images) if made else {})

    def manifest(self) -> dict:
        """{relative path: [digest, size, mtime_ns]} of the tracked files."""
        return {rel: list(v) for rel, v in sorted(self.files.items())}


def unchanged(folder: Path, files: dict) -> bool:
    """Whether ``folder`` holds exactly the files of a manifest, by size and modification time."""
    try:
        for rel, (_, size, mtime) in files.items():
            st = (folder / rel).stat()
            if (st.st_size, st.st_mtime_ns) != (size, mtime):
                return False
    except OSError:
        return False
    return Folder(folder, Cache(folder))._walk() == sorted(files)
