#!/usr/bin/env python3
"""Who scores after a goal, read off an `eval match --record` replay file.

After a goal the conceding team kicks off. For every goal that follows a goal this counts
whether the team kicking off scored it, and the time since the previous goal (the 3 s pause
included), over every game of the replay:

    eval match --home A --away B --games 2 --record g.replay && python3 scripts/kickoff_goals.py g.replay

The file layout is eval/src/replay.rs's: magic (8 bytes), version u32, header length u32,
header JSON, game count u32, then per game a frame count u32 and its frames, then an FNV-1a
hash; a frame is frame u32, half u8, score u8 × 2, ...; frames are 20 a second.
"""
import statistics
import struct
import sys

N_ROBOTS = 10
FRAME_BYTES = 4 + 1 + 2 + 2 + 6 + N_ROBOTS * 6
FPS = 20


def goals_after_goals(data: bytes):
    if data[:8] != b"SOCREPL\0":
        raise SystemExit("not a replay file")
    header_len = struct.unpack_from("<I", data, 12)[0]
    off = 16 + header_len
    games = struct.unpack_from("<I", data, off)[0]
    off += 4
    out = []  # (kicking-off team scored, seconds since the previous goal)
    for _ in range(games):
        frames = struct.unpack_from("<I", data, off)[0]
        off += 4
        prev, goals = None, []
        for k in range(frames):
            f = data[off + k * FRAME_BYTES : off + (k + 1) * FRAME_BYTES]
            frame, score = struct.unpack_from("<I", f, 0)[0], (f[5], f[6])
            if prev is not None and score != prev:
                goals.append((frame, 0 if score[0] > prev[0] else 1))
            prev = score
        off += frames * FRAME_BYTES
        for a, b in zip(goals, goals[1:]):
            out.append((b[1] != a[1], (b[0] - a[0]) / FPS))
    return out


def main():
    if len(sys.argv) != 2:
        raise SystemExit("usage: kickoff_goals.py REPLAY")
    with open(sys.argv[1], "rb") as fh:
        g = goals_after_goals(fh.read())
    if not g:
        print("no goal followed a goal")
        return
    kick = sum(1 for k, _ in g if k)
    gap = statistics.median(s for _, s in g)
    print(f"{len(g)} goals after a goal; scored by the team kicking off: {kick}; median {gap:.1f} s since the previous goal")


if __name__ == "__main__":
    main()
