"""A thin client of the soccer.v1 server: one method per RPC, errors as SoccerError. Steps go
over one `Play` stream (no call set-up per decision) where the server has it."""

from __future__ import annotations

import queue
from dataclasses import dataclass
from typing import Iterable, Optional, Sequence

import grpc

from soccer_client.v1 import soccer_pb2 as pb
from soccer_client.v1 import soccer_pb2_grpc as pb_grpc

DRIVERS = {
    "client": pb.DRIVER_CLIENT,
    "idle": pb.DRIVER_IDLE,
    "random": pb.DRIVER_RANDOM,
    "scripted": pb.DRIVER_SCRIPTED,
    "reference": pb.DRIVER_REFERENCE,
}
# robot models by name (docs/world.md, robot model; legged robots); "" the server's default
ROBOT_MODELS = {
    "": pb.ROBOT_MODEL_DEFAULT,
    "jointed": pb.ROBOT_MODEL_JOINTED,
    "simple": pb.ROBOT_MODEL_SIMPLE,
    "legged": pb.ROBOT_MODEL_LEGGED,
}


class SoccerError(Exception):
    """A call the server refused: `code` is its grpc.StatusCode, `message` its words."""

    def __init__(self, method: str, code: grpc.StatusCode, message: str):
        super().__init__(f"{method}: {code.name}: {message}")
        self.method = method
        self.code = code
        self.message = message


@dataclass(frozen=True)
class MatchInfo:
    """A created match: its id, the join tokens of its client-driven teams, and the owner
    token (the creator's credential: Reset, Snapshot, Restore and CloseMatch need it; a team's
    token only joins, observes and acts for its own team)."""

    match_id: str
    home_token: str
    away_token: str
    owner_token: str = ""


class _PlayStream:
    """One `Play` stream: each request put in is answered, in order, by one response."""

    def __init__(self, stub, metadata):
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._answers = stub.Play(iter(self._requests.get, None), metadata=metadata)

    def step(self, request: pb.StepRequest) -> pb.StepResponse:
        self._requests.put(request)
        return next(self._answers)

    def close(self) -> None:
        self._requests.put(None)
        self._answers.cancel()


class SoccerClient:
    """A connection to one server (`host:port`). `stream=False` sends every Step as its own
    call; by default Steps go over a Play stream, opened at the first Step (and again after a
    refusal ended it), or as calls where the server has no Play."""

    def __init__(
        self,
        addr: str,
        auth_token: Optional[str] = None,
        timeout_s: float = 120.0,
        stream: bool = True,
    ):
        opts = [
            ("grpc.max_receive_message_length", 256 << 20),
            ("grpc.max_send_message_length", 256 << 20),
        ]
        self.addr = addr
        self._channel = grpc.insecure_channel(addr, options=opts)
        self._stub = pb_grpc.SoccerStub(self._channel)
        self._metadata = [("authorization", f"Bearer {auth_token}")] if auth_token else None
        self._timeout = timeout_s
        self._stream_wanted = stream
        self._play: Optional[_PlayStream] = None

    @property
    def streams(self) -> bool:
        """Whether Steps go over a Play stream."""
        return self._stream_wanted

    def _step(self, request: pb.StepRequest) -> pb.StepResponse:
        if not self._stream_wanted:
            return self._call("Step", request)
        if self._play is None:
            self._play = _PlayStream(self._stub, self._metadata)
        try:
            return self._play.step(request)
        except grpc.RpcError as e:
            self._play = None
            if e.code() == grpc.StatusCode.UNIMPLEMENTED:
                # an older server: calls from now on
                self._stream_wanted = False
                return self._call("Step", request)
            # the refusal Step would have answered (it ended this stream; the next Step opens one)
            raise SoccerError("Step", e.code(), e.details() or "") from None
        except StopIteration:
            self._play = None
            raise SoccerError(
                "Step", grpc.StatusCode.UNAVAILABLE, "the server ended the Play stream"
            ) from None

    def _call(self, name: str, request):
        try:
            return getattr(self._stub, name)(
                request, metadata=self._metadata, timeout=self._timeout
            )
        except grpc.RpcError as e:  # every RpcError raised by a unary call is a grpc.Call
            raise SoccerError(name, e.code(), e.details() or "") from None

    def close(self) -> None:
        if self._play is not None:
            self._play.close()
            self._play = None
        self._channel.close()

    def __enter__(self) -> "SoccerClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- the RPCs -------------------------------------------------------------------------

    def spec(self) -> pb.Spec:
        return self._call("GetSpec", pb.GetSpecRequest())

    def create_match(
        self,
        *,
        seed: int = 0,
        worlds: int = 1,
        home: str = "client",
        away: str = "scripted",
        frame_skip: int = 0,
        half_frames: int = 0,
        window_decisions: int = 0,
        global_state: bool = True,
        deadline_ms: int = 0,
        join_timeout_ms: int = 0,
        robot_model: str = "",
    ) -> MatchInfo:
        """A match of `worlds` games; `home`/`away` is "client" or a built-in team;
        `robot_model` "jointed", "simple" or "legged" ("" the server's default)."""
        for side, d in (("home", home), ("away", away)):
            if d not in DRIVERS:
                raise ValueError(f"{side}={d!r}: one of {sorted(DRIVERS)}")
        if robot_model not in ROBOT_MODELS:
            raise ValueError(f"robot_model={robot_model!r}: one of {sorted(ROBOT_MODELS)}")
        r = self._call(
            "CreateMatch",
            pb.CreateMatchRequest(
                seed=seed,
                worlds=worlds,
                home=DRIVERS[home],
                away=DRIVERS[away],
                frame_skip=frame_skip,
                half_frames=half_frames,
                window_decisions=window_decisions,
                global_state=global_state,
                deadline_ms=deadline_ms,
                join_timeout_ms=join_timeout_ms,
                robot_model=ROBOT_MODELS[robot_model],
            ),
        )
        return MatchInfo(r.match_id, r.home_token, r.away_token, r.owner_token)

    def reset(self, match_id: str, token: str, worlds: Iterable[int] = ()) -> pb.StepResponse:
        return self._call(
            "Reset", pb.ResetRequest(match_id=match_id, token=token, worlds=list(worlds))
        )

    def step(
        self,
        match_id: str,
        token: str,
        actions: Sequence[Sequence[int]],
    ) -> pb.StepResponse:
        """One decision: `actions[world][slot]` discrete action ids, one list per world."""
        return self._step(
            pb.StepRequest(
                match_id=match_id,
                token=token,
                worlds=[pb.TeamActions(discrete=[int(a) for a in w]) for w in actions],
            ),
        )

    def step_raw(
        self, match_id: str, token: str, commands: Sequence[Sequence[dict]]
    ) -> pb.StepResponse:
        """One decision with raw commands: `commands[world][slot]` dicts of RawCommand fields."""
        return self._step(
            pb.StepRequest(
                match_id=match_id,
                token=token,
                worlds=[pb.TeamActions(raw=[pb.RawCommand(**c) for c in w]) for w in commands],
            ),
        )

    def observe(self, match_id: str, token: str) -> pb.StepResponse:
        return self._call("Observe", pb.ObserveRequest(match_id=match_id, token=token))

    def snapshot(self, match_id: str, token: str) -> bytes:
        return self._call("Snapshot", pb.SnapshotRequest(match_id=match_id, token=token)).data

    def restore(self, match_id: str, token: str, data: bytes) -> None:
        self._call("Restore", pb.RestoreRequest(match_id=match_id, token=token, data=data))

    def close_match(self, match_id: str, token: str) -> None:
        self._call("CloseMatch", pb.CloseMatchRequest(match_id=match_id, token=token))
