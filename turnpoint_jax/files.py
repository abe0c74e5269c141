"""Writing files without ever leaving a half-written one, and reading JSON strictly."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def _file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_FILE_MODE = _file_mode()


def atomic_write(
    path: str | os.PathLike,
    write: Callable[[IO], None],
    *,
    binary: bool = False,
    force: bool = False,
    exists: str = "exists (pass force=True to overwrite)",
) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it onto ``path``.

    A reader sees the old file or the whole new one, never a part; on any failure the temporary file is
    removed and ``path`` is untouched.

    Raises:
        FileExistsError: ``path`` exists and ``force`` is False (message: ``"{path}: {exists}"``).
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: {exists}")
    # A ".tmp" suffix: no glob for the real suffix (a folder of worlds, say) picks up a half-written file.
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:  # name the file asked for, not the temporary one
        raise OSError(e.errno, f"cannot write in its folder ({e.strerror})", str(path)) from None
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes files private (0600); outputs get the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_writable(folder: str | os.PathLike) -> None:
    """Make and remove a temporary file in ``folder``: what writing an output there does first.

    Raises:
        OSError: no file can be made there (its ``strerror`` says why).
    """
    fd, probe = tempfile.mkstemp(dir=folder, prefix=".turnpoint-check-", suffix=".tmp")
    os.close(fd)
    os.unlink(probe)


def atomic_write_text(path: str | os.PathLike, text: str, **kwargs: Any) -> None:
    """``atomic_write`` of a text."""
    atomic_write(path, lambda f: f.write(text), **kwargs)


class DuplicateKeyError(Exception):
    """A JSON object names one key twice (raised by ``reject_duplicate_keys``)."""

    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def reject_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict:
    """``json.loads(object_pairs_hook=...)`` that refuses an object with a repeated key."""
    d: dict = {}
    for key, value in pairs:
        if key in d:
            raise DuplicateKeyError(key)
        d[key] = value
    return d


class InputError(ValueError):
    """A problem with an input file: one line ``"<file>: <field>: <problem>"`` (picklable)."""

    def __init__(self, source: str, field_name: str, problem: str):
        self.source = source
        self.field = field_name
        self.problem = problem
        message = f"{source}: {field_name}: {problem}"
        super().__init__(message.replace("\r", " ").replace("\n", " "))

    def __reduce__(self):
        return (type(self), (self.source, self.field, self.problem))


class _ConstantError(ValueError):
    pass


def _reject_constant(name: str) -> float:
    raise _ConstantError(name)


def read_json_file(path: str | os.PathLike, error: type[InputError], *, allow_constants: bool = True) -> Any:
    """Parse a JSON file strictly, turning every problem into one ``error(path, field, problem)``.

    Repeated keys are refused; with ``allow_constants=False`` so are ``NaN`` and ``Infinity`` literals.
    So are a file name that is not valid UTF-8 and strings that are not valid Unicode (a lone surrogate
    escape such as ``"\\ud800"``): the file's name and its strings go into reports and tables, which are
    UTF-8.
    """
    source = str(path)
    if not _is_unicode(source):
        shown = source.encode("utf-8", "backslashreplace").decode("utf-8")
        raise error(shown, "(file)", "the file name is not valid UTF-8; rename the file")
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise error(source, "(file)", f"cannot read: {e.__class__.__name__}: {e}") from None
    hooks: dict[str, Any] = {"object_pairs_hook": reject_duplicate_keys}
    if not allow_constants:
        hooks["parse_constant"] = _reject_constant
    try:
        data = json.loads(text, **hooks)
    except json.JSONDecodeError as e:
        raise error(
            source, "(json)", f"malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}"
        ) from None
    except DuplicateKeyError as e:
        raise error(source, "(json)", f"duplicate key {e.key!r}") from None
    except _ConstantError as e:
        raise error(source, "(json)", f"{e} is not a JSON number") from None
    except RecursionError:
        raise error(source, "(json)", "nested too deeply") from None
    except ValueError as e:  # an integer literal beyond Python's digit limit for int conversion
        raise error(source, "(json)", f"unreadable number: {e}") from None
    if not _is_unicode(json.dumps(data, ensure_ascii=False)):
        problem = "a string holds a lone surrogate escape (such as \\ud800): not valid Unicode"
        raise error(source, "(json)", problem)
    return data


def _is_unicode(text: str) -> bool:
    """Whether ``text`` can be written as UTF-8 (it holds no lone surrogate)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True
