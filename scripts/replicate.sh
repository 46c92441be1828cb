#!/usr/bin/env bash
# The paper's experiment, scaled (docs/replication.md), as one command:
#   1. train TSHCT-DRQN, TSHCT-Dueling DRQN, QMIX, VDN and COMA with self-play
#      (configs/replication/, the same seed and budget for each);
#   2. curves of every run's policy snapshots against the final COMA, VDN and QMIX teams and
#      the built-in scripted team (eval curve);
#   3. Table 1 (TSHCT at half and full budget against the final QMIX, VDN and COMA teams),
#      Table 2 (TSHCT-Dueling against TSHCT-DRQN at half and full budget, both ways) and
#      every final team against the scripted team, 10-minute matches (eval match);
#   4. results/replication_v2/summary.md with every table, and timings.
# On the default world (jointed v2). results/replication/ holds the same experiment on the
# first jointed build (v1), run at b211b09^, where v1 was the default (docs/replication_v1.md).
# It resumes: a finished run, curve cell or match is skipped; a killed run continues from its
# last checkpoint. So the experiment can be run in parts.
#
#   bash scripts/replicate.sh            # the scaled experiment into results/replication_v2/
#   bash scripts/replicate.sh --smoke    # a few hundred windows a run, one game a pairing
#   STAGES="train" bash scripts/replicate.sh   # only some stages (train curves tables scripted summary)
#   SEED=1 RUNS="tshct vdn" STAGES="train scripted" OUT=results/replication_v2/seed1 \
#       RUNS_DIR=runs/replication_seed1 bash scripts/replicate.sh   # another seed of two runs
#   SEEDS="0 1 2" bash scripts/replicate.sh   # every seed in turn, each into OUT/seed<k>/
#
# Environment: OUT (results directory), RUNS_DIR (run directories with checkpoints and
# replay; not committed), SEED (default 0) or SEEDS (a list: each seed's results go to
# OUT/seed<k>, its runs to RUNS_DIR/seed<k>), STAGES, RUNS (default all five), PROFILE (release;
# debug for --smoke), TRAINER and EVAL (prebuilt binaries: then nothing is built).
# Every match is played both ways (each side at home in half the games).
set -euo pipefail
cd "$(dirname "$0")/.."

SMOKE=0
for a in "$@"; do
    case "$a" in
        --smoke) SMOKE=1 ;;
        *) echo "usage: $0 [--smoke]" >&2; exit 2 ;;
    esac
done

if [ -n "${SEEDS:-}" ]; then
    # one pass of this script a seed, each resumable on its own
    base_out="${OUT:-$([ "$SMOKE" = 1 ] && echo target/replication_smoke || echo results/replication_v2)}"
    base_runs="${RUNS_DIR:-$([ "$SMOKE" = 1 ] && echo "$base_out/runs" || echo runs/replication_v2)}"
    dirs=()
    for s in $SEEDS; do
        echo "==== seed $s"
        SEEDS="" SEED="$s" OUT="$base_out/seed$s" RUNS_DIR="$base_runs/seed$s" bash "$0" "$@"
        dirs+=("$base_out/seed$s")
    done
    # every seed's figures with their spread (docs/replication.md, seeds and spread)
    prof="${PROFILE:-$([ "$SMOKE" = 1 ] && echo debug || echo release)}"
    "${EVAL:-target/$prof/eval}" aggregate "${dirs[@]}" --out "$base_out/aggregate"
    if [ "$SMOKE" = 1 ]; then
        rows=$(grep -c '^| table1/' "$base_out/aggregate/aggregate.md" || true)
        if [ "$rows" -lt 24 ]; then echo "smoke: aggregate.md has $rows Table 1 rows, want 24" >&2; exit 1; fi
        claims=$(grep -c '^| Table 1 | ' "$base_out/aggregate/aggregate.md" || true)
        if [ "$claims" -lt 6 ]; then echo "smoke: aggregate.md judges $claims Table 1 claims, want 6" >&2; exit 1; fi
        echo "smoke: the seeds aggregate"
    fi
    exit 0
fi
SEED="${SEED:-0}"
ALL_STAGES="train curves tables scripted summary"
STAGES="${STAGES:-$ALL_STAGES}"
read -r -a RUNS <<< "${RUNS:-tshct tshct_dueling qmix vdn coma}"
if [ "$SMOKE" = 1 ]; then
    OUT="${OUT:-target/replication_smoke}"
    RUNS_DIR="${RUNS_DIR:-$OUT/runs}"
    EPISODES=(--windows 300)
    CURVE_GAMES=1; CURVE_MIN=0.5
    MATCH_GAMES=1; MATCH_MIN=0.5
    SCRIPTED_GAMES=1
else
    OUT="${OUT:-results/replication_v2}"
    RUNS_DIR="${RUNS_DIR:-runs/replication_v2}"
    EPISODES=()
    CURVE_GAMES=10; CURVE_MIN=2
    MATCH_GAMES=10; MATCH_MIN=10
    SCRIPTED_GAMES=20
fi

# the binaries, built once: release, or the test profile's (also optimised) for the smoke run
PROFILE="${PROFILE:-$([ "$SMOKE" = 1 ] && echo debug || echo release)}"
if [ -n "${TRAINER:-}" ] && [ -n "${EVAL:-}" ]; then
    :  # prebuilt (e.g. copies kept apart from a tree being edited)
elif [ "$PROFILE" = release ]; then
    cargo build --release -q -p trainer -p eval
else
    cargo build -q -p trainer -p eval
fi
TRAINER="${TRAINER:-target/$PROFILE/trainer}"
EVAL="${EVAL:-target/$PROFILE/eval}"
mkdir -p "$OUT" "$RUNS_DIR"
TIMINGS="$OUT/timings.tsv"
[ -f "$TIMINGS" ] || printf 'stage\tseconds\n' > "$TIMINGS"

has_stage() { [[ " $STAGES " == *" $1 "* ]]; }
SKIPPED=0
timed() {  # timed NAME CMD...: runs CMD, appends its wall time unless CMD found it done (SKIPPED=1)
    local name="$1"; shift
    local t0; t0=$(date +%s)
    SKIPPED=0
    "$@"
    [ "$SKIPPED" = 1 ] || printf '%s\t%s\n' "$name" "$(( $(date +%s) - t0 ))" >> "$TIMINGS"
}

# The first snapshot of a run taken at or after `at` windows.
snapshot_at() {
    local run="$1" at="$2"
    for d in "$RUNS_DIR/$run"/policies/*/; do
        local w; w=$(basename "$d")
        if [ $((10#$w)) -ge "$at" ]; then echo "${d%/}"; return; fi
    done
    return 1
}

train_one() {
    local r="$1" dir="$RUNS_DIR/$1" pub="$OUT/$1"
    if [ -f "$dir/done" ]; then echo "== $r: trained (skipped)"; SKIPPED=1; return; fi
    if [ -d "$pub/policies" ] && [ -f "$pub/metrics.jsonl" ]; then
        # published with its snapshots (publish_run): what the later stages need comes back from
        # the results, so a lost run directory is not trained again
        echo "== $r: trained (restored from $pub)"
        rm -rf "$dir"; mkdir -p "$dir"
        cp "$pub/metrics.jsonl" "$pub/metrics.png" "$pub/metrics.svg" "$dir/"
        cp -r "$pub/policies" "$dir/policies"
        touch "$dir/done"; SKIPPED=1; return
    fi
    # the trainer judges the folder (--resume): a checkpoint, checkpoint.old included (a save
    # killed between its renames), is resumed, none starts the run; it leaves `done` at the end
    echo "== $r: training (resumed from a checkpoint the trainer finds)"
    "$TRAINER" train --resume --config "configs/replication/$r.toml" --seed "$SEED" ${EPISODES[@]+"${EPISODES[@]}"} --out "$dir"
    [ -f "$dir/done" ] || { echo "== $r: the trainer left no $dir/done" >&2; return 1; }
}

# What is committed of a run: its metrics, plot, every policy snapshot (what the curves are
# drawn from) and, by name, the final and half-budget policies.
publish_run() {
    local r="$1" dir="$RUNS_DIR/$1" dst="$OUT/$1"
    mkdir -p "$dst"
    cp "$dir/metrics.jsonl" "$dir/metrics.png" "$dir/metrics.svg" "$dst/"
    rm -rf "$dst/policies.tmp"
    cp -r "$dir/policies" "$dst/policies.tmp"
    rm -rf "$dst/policies"; mv "$dst/policies.tmp" "$dst/policies"
    local last; last=$(ls -d "$dir"/policies/*/ | tail -1)
    local total; total=$((10#$(basename "$last")))
    local half; half=$(snapshot_at "$r" $((total / 2)))
    rm -rf "$dst/policy" "$dst/policy_half"
    cp -r "${last%/}" "$dst/policy"
    cp -r "$half" "$dst/policy_half"
}

if has_stage train; then
    for r in "${RUNS[@]}"; do
        timed "train $r" train_one "$r"
        publish_run "$r"
    done
fi

curve_one() {  # curve_one OPPONENT OUTDIR RUN=DIR...: eval curve (resumes from its cells)
    local spec="$1" out="$2"; shift 2
    local had=0; [ -f "$out/curve.json" ] && had=1
    "$EVAL" curve "$@" --opponent "$spec" \
        --games "$CURVE_GAMES" --minutes "$CURVE_MIN" --seed "$SEED" --out "$out"
    SKIPPED=$had
}
if has_stage curves; then
    args=()
    for r in "${RUNS[@]}"; do args+=("$r=$RUNS_DIR/$r"); done
    for opp in coma vdn qmix scripted; do
        spec="$OUT/$opp/policy"
        [ "$opp" = scripted ] && spec=scripted
        echo "== curves against $opp"
        timed "curves vs $opp" curve_one "$spec" "$OUT/curves/vs_$opp" "${args[@]}"
    done
fi

match() {  # match OUTDIR HOME AWAY GAMES
    local out="$1" home="$2" away="$3" games="$4"
    if [ -f "$out/match.json" ]; then SKIPPED=1; return; fi
    PLAYED=1
    "$EVAL" match --home "$home" --away "$away" --games "$games" --minutes "$MATCH_MIN" \
        --seed "$SEED" --both-ways --out "$out" >/dev/null
}

tables() {
    local t="$OUT/tables"
    PLAYED=0
    for opp in qmix vdn coma; do
        match "$t/table1/tshct_half_vs_$opp" "$OUT/tshct/policy_half" "$OUT/$opp/policy" "$MATCH_GAMES"
        match "$t/table1/tshct_full_vs_$opp" "$OUT/tshct/policy" "$OUT/$opp/policy" "$MATCH_GAMES"
    done
    # the paper's 2 × 2 (Dueling at half and full budget against DRQN at half and full); every
    # match is played both ways, so DRQN at home is in each of them already
    for b in half full; do
        local p=policy; [ "$b" = half ] && p=policy_half
        for c in half full; do
            local q=policy; [ "$c" = half ] && q=policy_half
            match "$t/table2/dueling_${b}_vs_drqn_${c}" "$OUT/tshct_dueling/$p" "$OUT/tshct/$q" "$MATCH_GAMES"
        done
    done
    # a match found done sets SKIPPED; the stage is skipped only if none was played
    SKIPPED=0; [ "$PLAYED" = 1 ] || SKIPPED=1
}
if has_stage tables; then
    echo "== tables"
    timed tables tables
fi
if has_stage scripted; then
    echo "== every final team against the scripted team"
    for r in "${RUNS[@]}"; do
        timed "scripted $r" match "$OUT/tables/vs_scripted/$r" "$OUT/$r/policy" scripted "$SCRIPTED_GAMES"
    done
fi

# One Markdown table of every match under a folder, a row each (the paper's columns).
table_of() {
    echo "| home | away | games | score | concede | score diff | score-concede rate | win rate | draw rate |"
    echo "|---|---|---|---|---|---|---|---|---|"
    for d in "$@"; do
        [ -f "$d/match.md" ] && sed -n 3p "$d/match.md" | sed "s#$OUT/##g"
    done
}
if has_stage summary; then
    # the training curves of every run, overlaid (total reward, and the training-time games
    # against the scripted team)
    plot_args=()
    for r in "${RUNS[@]}"; do plot_args+=("$OUT/$r"); done   # the published metrics.jsonl
    "$EVAL" plot "${plot_args[@]}" --out "$OUT/plots"
    s="$OUT/summary.md"
    {
        echo "# Scaled replication: measured results"
        echo
        echo "Made by \`scripts/replicate.sh\` (seed $SEED). Policies are named by their run directory under \`$OUT/\`."
        echo
        echo "## Table 1: TSHCT at half and full budget against the final baselines"
        echo
        table_of "$OUT"/tables/table1/tshct_half_vs_{qmix,vdn,coma} "$OUT"/tables/table1/tshct_full_vs_{qmix,vdn,coma}
        echo
        echo "## Table 2: TSHCT-Dueling DRQN against TSHCT-DRQN"
        echo
        table_of "$OUT"/tables/table2/{dueling_half_vs_drqn_half,dueling_half_vs_drqn_full,dueling_full_vs_drqn_half,dueling_full_vs_drqn_full}
        echo
        echo "## Every final team against the scripted team"
        echo
        table_of $(for r in "${RUNS[@]}"; do echo "$OUT/tables/vs_scripted/$r"; done)
        echo
        echo "## Best 10 consecutive games (score-concede rate) over the snapshots"
        echo
        echo "| run | vs coma | vs vdn | vs qmix | vs scripted |"
        echo "|---|---|---|---|---|"
        for r in "${RUNS[@]}"; do
            row="| $r |"
            for opp in coma vdn qmix scripted; do
                f="$OUT/curves/vs_$opp/curve.md"
                v=$( [ -f "$f" ] && grep "^| $r |" "$f" | awk -F'|' '{gsub(/ /,"",$4); print $4}' )
                row="$row ${v:-—} |"
            done
            echo "$row"
        done
        echo
        echo "## Wall time (seconds)"
        echo
        echo "| stage | seconds |"
        echo "|---|---|"
        # summed over the invocations (a stage resumed after a kill adds up)
        tail -n +2 "$TIMINGS" | awk -F'\t' '!($1 in t) {order[n++] = $1} {t[$1] += $2}
            END {for (i = 0; i < n; i++) print "| " order[i] " | " t[order[i]] " |"}'
    } > "$s.tmp"
    mv "$s.tmp" "$s"
    cat "$s"
fi

# The smoke run checks that every stage left what it should (the test suite runs it).
if [ "$SMOKE" = 1 ] && [ "$STAGES" = "$ALL_STAGES" ]; then
    missing=0
    want=()
    for r in "${RUNS[@]}"; do
        want+=("$OUT/$r/policy/policy.json" "$OUT/$r/policy_half/policy.json" "$OUT/$r/metrics.jsonl"
               "$OUT/tables/vs_scripted/$r/match.json")
    done
    for opp in coma vdn qmix scripted; do
        want+=("$OUT/curves/vs_$opp/curve.csv" "$OUT/curves/vs_$opp/curve.png" "$OUT/curves/vs_$opp/curve.json")
    done
    for opp in qmix vdn coma; do
        want+=("$OUT/tables/table1/tshct_half_vs_$opp/match.json" "$OUT/tables/table1/tshct_full_vs_$opp/match.json")
    done
    for f in "${want[@]}"; do
        if [ ! -s "$f" ]; then echo "smoke: missing $f" >&2; missing=1; fi
    done
    rows=$(grep -c '^| [^|]*policy' "$OUT/summary.md" || true)
    if [ "$rows" -ne 15 ]; then echo "smoke: summary.md has $rows match rows, want 15" >&2; missing=1; fi
    [ -s "$OUT/plots/total_reward.png" ] || { echo "smoke: no training plot" >&2; missing=1; }
    [ "$missing" = 0 ] && echo "smoke: every stage's output is there"
    exit "$missing"
fi
