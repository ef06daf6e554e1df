"""Talk to a rating studio from a running job, or start one.

    import r4.studio
    live = r4.studio.launch("ratings/", port=8000)      # r4 studio --live
    print(live.url)                                     # open it in a browser
    client = live.client()                              # or StudioClient.from_project("ratings/")
    client.submit("round-0", rollouts, priority=[...])
    answer = client.ratings(cursor=0, wait=30)          # as ratings land on disk

The studio is the ``r4`` command (``R4_BIN``, or ``r4`` on ``PATH``: ``cargo
install --path r4-train`` puts it there). Every request carries the access
token; the studio keeps each batch and rating on disk before it answers.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Sequence

if TYPE_CHECKING:
    from ._r4 import _Path

__all__ = ["StudioClient", "StudioError", "Launched", "launch"]


class StudioError(RuntimeError):
    """The studio refused a request (its message says why) or cannot be reached."""


class StudioClient:
    """The live API of a studio at ``url`` (``http://host:port``) with ``token``."""

    def __init__(self, url: str, token: str, timeout: float = 90.0):
        self.url = url.rstrip("/")
        self.token = token
        self.timeout = timeout

    @staticmethod
    def from_project(project: _Path) -> "StudioClient":
        """The studio serving ``project`` (it writes ``server.json`` there when
        started with ``--live``)."""
        p = Path(project) / "server.json"
        try:
            info = json.loads(p.read_text())
        except FileNotFoundError:
            raise StudioError(f"{p} not found: is `r4 studio --live --project {project}` running?") from None
        return StudioClient(info["url"], info["token"])

    def _request(self, method: str, path: str, body: Optional[bytes] = None,
                 kind: Optional[str] = None, timeout: Optional[float] = None) -> Any:
        req = urllib.request.Request(self.url + path, data=body, method=method,
                                     headers={"X-R4-Token": self.token})
        if kind:
            req.add_header("Content-Type", kind)
        try:
            with urllib.request.urlopen(req, timeout=timeout or self.timeout) as r:
                return json.loads(r.read())
        except urllib.error.HTTPError as e:
            try:
                msg = json.loads(e.read()).get("error", str(e))
            except Exception:
                msg = str(e)
            raise StudioError(f"{method} {path.split('?')[0]}: {e.code}: {msg}") from None
        except (urllib.error.URLError, OSError) as e:
            raise StudioError(f"cannot reach the studio at {self.url}: {e}") from None

    def state(self) -> dict:
        """The studio's state (trajectories, classes, labels, counts, raters' pace)."""
        return self._request("GET", "/api/state")

    def submit(self, name: str, rollouts: Any, priority: Optional[Sequence[float]] = None) -> dict:
        """Adds ``rollouts`` (an :class:`r4.Rollouts`, or ``.npz`` bytes) as
        the batch ``name``: ``{"first", "count", "existed"}``. A name already
        taken adds nothing and answers with that batch, so sending again after
        a failure or a restart is safe."""
        body = rollouts if isinstance(rollouts, (bytes, bytearray)) else rollouts.to_bytes()
        q = {"batch": name}
        if priority is not None:
            q["priority"] = ",".join(repr(float(p)) for p in priority)
        return self._request("POST", "/api/live/submit?" + urllib.parse.urlencode(q), bytes(body),
                             "application/octet-stream")

    def ratings(self, cursor: int = 0, wait: float = 0.0) -> dict:
        """The combined ratings that changed in records ``cursor`` on, waiting up
        to ``wait`` seconds (at most 60) for one: ``{"cursor", "ratings":
        [{"traj", "batch", "row", "rating", "raters"}], "pending"}``."""
        q = urllib.parse.urlencode({"cursor": int(cursor), "wait": float(wait)})
        return self._request("GET", "/api/live/ratings?" + q, timeout=wait + self.timeout)


class Launched:
    """An ``r4 studio --live`` process started by :func:`launch`."""

    def __init__(self, proc: subprocess.Popen, project: Path, url: str, token: str):
        self.proc, self.project, self.base, self.token = proc, project, url, token

    @property
    def url(self) -> str:
        """The page to open, with the token."""
        return f"{self.base}/?token={self.token}"

    def client(self) -> StudioClient:
        """A client of this studio."""
        return StudioClient(self.base, self.token)

    def stop(self) -> None:
        """Ends the studio (every acknowledged rating is already on disk)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> "Launched":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def r4_command() -> str:
    """The ``r4`` command: ``R4_BIN``, or ``r4`` on ``PATH``."""
    exe = os.environ.get("R4_BIN") or shutil.which("r4")
    if not exe:
        raise StudioError("the r4 command is not found: set R4_BIN or put r4 on PATH "
                          "(cargo install --path r4-train)")
    return exe


def launch(project: _Path, port: int = 0, data: Any = None, classes: Optional[int] = None,
           labels: Optional[Sequence[str]] = None, token: Optional[str] = None,
           extra: Sequence[str] = (), timeout: float = 60.0) -> Launched:
    """Starts ``r4 studio --live --project PROJECT`` (with ``--data`` when given)
    and waits until it serves. ``port=0`` picks a free one; ``extra`` are more
    ``r4 studio`` options."""
    project = Path(project)
    cmd = [r4_command(), "studio", "--live", "--project", str(project), "--port", str(port)]
    if data is not None:
        cmd += ["--data", str(data)]
    if classes is not None:
        cmd += ["--classes", str(classes)]
    if labels is not None:
        cmd += ["--labels", ",".join(labels)]
    if token is not None:
        cmd += ["--token", token]
    cmd += list(extra)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None  # stdout=PIPE
    deadline, out = time.time() + timeout, []
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        out.append(line)
        if line.startswith("open "):
            url = line.split()[1]
            base, tok = url.split("/?token=")
            # The rest of its output is not read: let it go nowhere.
            threading_drain(proc)
            return Launched(proc, project, base, tok)
    proc.kill()
    raise StudioError("r4 studio did not start:\n" + "".join(out))


def threading_drain(proc: subprocess.Popen) -> None:
    """Reads ``proc``'s output on a daemon thread, so it never blocks on a full pipe."""
    import threading

    def drain() -> None:
        for _ in proc.stdout or ():
            pass

    threading.Thread(target=drain, daemon=True).start()
