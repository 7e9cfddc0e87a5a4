#!/usr/bin/env bash
# The GPU benchmarks in one call of the device tool (at most 10 minutes a call), most
# important first, each under its own time limit so that one slow step cannot take the
# rest with it; logs and results are packed into $OUT/results.tgz after every step, and the
# output also goes to $OUT/live.log line by line (what comes back from a call cut off mid-step).
#
#   device run, carry [".whl"], from the repo root:
#     python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
#       --target .site .whl/*.whl && export PYTHONPATH=$PWD/.site:$PWD || exit;
#     bash benchmarks/run_gpu.sh [STEP ...]
#   then, here: bash benchmarks/take_gpu_results.sh FILES_AT h100|h200 (the card in card.txt)
#
# Steps (default: parity rollout xmeans svm perception, in that order), each with its time
# limit in seconds in the case below; a call is at most 600 s, so choose steps whose limits
# fit it (the short forms fit together in one call). What each step measured, and on which
# card, is in RESULTS.md and benchmarks/results/; the time a step needs on a card, in its
# JSON and live.log.
set -uo pipefail
export PYTHONUNBUFFERED=1 PYTHONPATH="${PYTHONPATH:-$PWD}:$PWD/benchmarks"
OUT="${OUT:-/tmp/out}"
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total --format=csv | tee "$OUT/card.txt"
# The figures of merit are the package's (devjax bench); the studies stay scripts here.
BENCH="python3 -m devjax.cli bench"
# NVIDIA Warp for the mjx-warp steps: benchmarks/pack_warp.sh's two parts, carried in two
# calls in a row (.warp/ is ignored, so the first call's part waits on the warm machine),
# unpacked once into .warp/site; Warp's compiled kernels are kept beside it.
if [[ -f .warp/warp.tar.xz.part-00 && -f .warp/warp.tar.xz.part-01 && ! -d .warp/site/warp ]]; then
  mkdir -p .warp/site && cat .warp/warp.tar.xz.part-00 .warp/warp.tar.xz.part-01 | python3 -c \
    "import sys, tarfile; tarfile.open(fileobj=sys.stdin.buffer, mode='r|xz').extractall('.warp/site')"
fi
if [[ -d .warp/site/warp ]]; then
  export PYTHONPATH="$PWD/.warp/site:$PYTHONPATH" WARP_CACHE_PATH="$PWD/.warp/cache"
fi
python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__, jax.devices())"

# Only this call's result files, as one archive (and live.log): the device returns at most 8
# files from $OUT. Logs, JSON and RESULTS.md are staged outside $OUT and packed after every step (into a
# temporary name first, so a call cut off mid-pack still leaves the last whole archive).
STAGE=$(mktemp -d)
save() {
  cp benchmarks/RESULTS.md "$STAGE/" 2>/dev/null
  find benchmarks/results -name '*.json' -newer "$OUT/card.txt" -exec cp {} "$STAGE/" \; 2>/dev/null
  tar czf "$OUT/results.tgz.part" -C "$STAGE" . && mv "$OUT/results.tgz.part" "$OUT/results.tgz"
}
step() {  # step NAME SECONDS COMMAND...
  local name=$1 limit=$2
  shift 2
  echo "== $name (limit ${limit} s)" | tee -a "$OUT/live.log"
  # Also appended to $OUT/live.log as it comes, so a call that the device cuts off (its
  # budget or timeout_s, shorter than this step's limit) still brings back how far it got;
  # grep passes each line on at once, or a kill would lose what it holds.
  timeout "$limit" "$@" 2>&1 | grep --line-buffered -v "Failed to import" | tee -a "$STAGE/$name.log" "$OUT/live.log"
  save
}

steps=("$@")
[[ ${#steps[@]} -eq 0 ]] && steps=(parity rollout xmeans svm perception)
for s in "${steps[@]}"; do
  case $s in
    parity) step parity 200 python3 benchmarks/bench_parity.py --n 4096 --threads "$(nproc)" \
      --variant "cap16:" --variant "full:max_contact_points=None" ;;
    # Each rollout step ends with the CPU engine on this host's cores, for the ratio.
    rollout) step rollout 300 $BENCH rollout --backend mjx \
      --batches 4096 65536
      step rollout-host 40 $BENCH rollout --backend cpu --batches 1024 \
      --threads "$(nproc)" --tag host ;;
    xmeans) step xmeans 90 $BENCH xmeans --sizes 100000 10000 \
      --dims 400 16 --skip-sklearn-above 0 ;;
    svm) step svm 140 $BENCH svm --grid-sizes 2000 10000 \
      --fit-sizes 50000 --skip-sklearn-above 2000 ;;
    perception) step perception 200 $BENCH perception --backend mjx \
      --batch 128 --swipes 4096 ;;
    # Parity on 256 swipes; the rollout table at 1k-64k worlds (warm-up, then a timed run,
    # at the small sizes; the first run after the ahead-of-time build at the large ones);
    # the CPU engine on the host's cores for each ratio.
    parity256) step parity256 120 python3 benchmarks/bench_parity.py --n 256 \
      --threads "$(nproc)" --no-warmup ;;
    # The whole table on one card, the warm-up kept at the small sizes (a one-off start-up
    # cost would show there) and skipped at the large ones (after the ahead-of-time build
    # the first run is already the steady state: at 4,096, the warm-up run's time against
    # the timed one says how far that holds).
    rollout-table) step rollout-small 130 $BENCH rollout --backend mjx \
      --batches 1024 4096 --tag small
      step rollout-large 240 $BENCH rollout --backend mjx \
      --batches 16384 65536 --no-warmup --tag large
      step rollout-host 40 $BENCH rollout --backend cpu --batches 1024 \
      --threads "$(nproc)" --tag host
      step rollout-dt4 110 $BENCH rollout --backend mjx \
      --batches 65536 --no-warmup --set ls_iterations=4 --set timestep=0.004 --tag dt4
      step rollout-dt4-host 30 $BENCH rollout --backend cpu \
      --batches 1024 --threads "$(nproc)" --set ls_iterations=4 --set timestep=0.004 \
      --tag dt4-host ;;
    # The table's parts, one step each.
    rollout-1k) step rollout-1k 60 $BENCH rollout --backend mjx \
      --batches 1024 --tag 1k ;;
    rollout-64k) step rollout-64k 200 $BENCH rollout --backend mjx \
      --batches 65536 --no-warmup --tag 64k ;;
    rollout-host) step rollout-host 40 $BENCH rollout --backend cpu \
      --batches 1024 --threads "$(nproc)" --tag host ;;
    # Where a step's time goes once the card is full (65,536 worlds), at 6/8 and 6/4.
    phases64k) step phases64k 130 python3 benchmarks/bench_mjx_step.py --batch 65536 --phases \
      --variant "i6ls8:" --variant "i6ls4:ls_iterations=4" ;;
    # Settings the CPU engine's patterns allow (bench_settings.py), at the largest batches,
    # with the CPU engine under the same settings for the ratio.
    rollout-ls4) step rollout-ls4 150 $BENCH rollout --backend mjx \
      --batches 65536 --no-warmup --set ls_iterations=4 --tag ls4
      step rollout-ls4-host 40 $BENCH rollout --backend cpu \
      --batches 1024 --threads "$(nproc)" --set ls_iterations=4 --tag ls4-host ;;
    rollout-dt4) step rollout-dt4 110 $BENCH rollout --backend mjx \
      --batches 65536 --no-warmup --set ls_iterations=4 --set timestep=0.004 --tag dt4
      step rollout-dt4-host 30 $BENCH rollout --backend cpu \
      --batches 1024 --threads "$(nproc)" --set ls_iterations=4 --set timestep=0.004 \
      --tag dt4-host ;;
    rollout-short) step rollout 160 $BENCH rollout --backend mjx \
      --batches 4096 16384
      step rollout-host 40 $BENCH rollout --backend cpu --batches 1024 \
      --threads "$(nproc)" --tag host ;;
    parity-short) step parity 130 python3 benchmarks/bench_parity.py --n 1024 \
      --threads "$(nproc)" --variant "cap16:" ;;
    # The whole X-means table on the card: N 1e3-1e5 x D 16, 400, scikit-learn's k sweep
    # up to 1e4.
    xmeans-table) step xmeans-table 110 $BENCH xmeans \
      --sizes 1000 10000 100000 --dims 16 400 --skip-sklearn-above 10000 ;;
    xmeans-short) step xmeans 80 $BENCH xmeans --sizes 100000 --phases \
      --dims 400 16 --skip-sklearn-above 0 ;;
    svm-short) step svm 90 $BENCH svm --grid-sizes 2000 \
      --fit-sizes 50000 --skip-sklearn-above 2000 ;;
    # Stage III's ablation (issue 49) on the host's cores (MuJoCo C physics, the learners
    # and the planner on the card), the four variants at once; a call cut off resumes the
    # runs (--resume) in the next call on a warm machine.
    ablation) step ablation 540 env XLA_PYTHON_CLIENT_MEM_FRACTION=0.2 python3 \
      benchmarks/bench_stage3_ablation.py --out runs/ablation --tag card --jobs 5 \
      --set backend=cpu ml.compare=false stage2.splits=10 stage3.emulation_goals=0 \
      stage3.sweep_demos=0 stage3.oracle_seeds=4 ;;
    # The GPU-marked tests (pytest from .whl): MJX parity on 256 swipes, the compiled
    # pallas SMO against the XLA loop.
    gpu-tests) step gpu-tests 150 env DEVJAX_TEST_PLATFORMS=cuda,cpu python3 -m pytest -q \
      -m gpu -p no:cacheprovider tests/test_svm_pallas.py tests/test_parity_gpu.py ;;
    # The SMO loop as an XLA while loop and inside one Pallas kernel, same run.
    svm-pallas) step svm-pallas 100 $BENCH svm --grid-sizes 2000 \
      --fit-sizes --skip-sklearn-above 2000 --solver xla --solver pallas ;;
    perception-short) step perception 80 $BENCH perception \
      --backend mjx --batch 128 --swipes 1024 ;;
    # Perception against the physics of a fuller card (8,192 and 16,384 worlds a call).
    perception-8k) step perception-8k 130 $BENCH perception \
      --backend mjx --batch 128 --swipes 8192 ;;
    perception-16k) step perception-16k 160 $BENCH perception \
      --backend mjx --batch 128 --swipes 16384 ;;
    # The pipeline on the card, about one call each: Stage I at N = 1e5, tactile only, at
    # 32,768 worlds a call (the card is full well below that, and fewer, larger chunks mean
    # fewer compiles); the paper configuration's Stages I and II (ml.compare fits the jitted
    # kernels and scikit-learn in the same run).
    # Touch by proximity and the new hand (issue 30) against the code before them, side
    # by side on this card: MJX-CPU contact-pattern agreement under both sensings, and MJX
    # throughput. The code before is 129a6ec, unpacked by the caller into .before/ (git
    # archive 129a6ec | tar -x -C .before; carry it); its JSON is tagged before-touch.
    touch) step touch-parity 170 python3 benchmarks/bench_parity.py --n 2048 \
      --threads "$(nproc)" --variant "proximity:" --variant "force:touch=force"
      step touch-rollout 150 $BENCH rollout --backend mjx \
      --batches 16384 --no-warmup --tag proximity
      [[ -d .before ]] && step touch-rollout-before 150 env \
        PYTHONPATH="$PWD/.site:$PWD/.before" python3 .before/benchmarks/bench_rollout.py \
        --backend mjx --batches 16384 --no-warmup --tag before-touch \
        && cp .before/benchmarks/results/*before-touch* benchmarks/results/ && save ;;
    # Stage I at N = 10,000 over the ten seeds (tactile channels), resumable: a call cut
    # off at its limit leaves the finished seeds in runs/, and the next call (on the warm
    # machine) goes on from there. The sweep's summaries come back in sweep_seeds_1e4.tgz.
    stage1-seeds-1e4) step stage1-seeds-1e4 540 python3 -m devjax.cli sweep \
      configs/sweep_seeds.yaml --stages 1 --resume --quiet --out runs/sweep_seeds_1e4 \
      backend=mjx stage1.n=10000 stage1.perceive=false stage1.batch=10000
      (cd runs && find sweep_seeds_1e4 \( -name '*.json' -o -name '*.csv' -o -name '*.md' \) \
        -print0 | tar czf "$OUT/sweep_seeds_1e4.tgz" --null -T -) ;;
    stage1-1e5) step stage1-1e5 560 python3 benchmarks/bench_pipeline.py --stages 1 \
      --cold-only --set backend=mjx --set stage1.n=100000 --set stage1.perceive=false \
      --set stage1.batch=32768 ;;
    # Stage II of the paper configuration is ~900 small executions over 26 objects: on the
    # MJX engine nearly all of it would be compiles (one per object group and chunk size),
    # so here the host's CPU engine runs the physics and the card the perception and the
    # learning (JAX's default device); stage2-mjx puts the physics on the card too.
    stage2) step stage2 400 python3 benchmarks/bench_pipeline.py --stages 1,2 --cold-only \
      --set backend=cpu ;;
    stage2-pallas) step stage2-pallas 400 python3 benchmarks/bench_pipeline.py --stages 1,2 \
      --cold-only --set backend=cpu --set ml.solver=pallas ;;
    stage2-mjx) step stage2-mjx 560 python3 benchmarks/bench_pipeline.py --stages 1,2 \
      --cold-only --set backend=mjx ;;
    # Issue 51's exploration study at ten times the paper's Stage II budget (3,600
    # executions a run in 20 rounds): the host's CPU engine runs the physics, the card the
    # learners, as stage2 above. EXPLORE_SET narrows it to fit a call (rules, seeds); with
    # "--resume" in it, a call on the warm machine goes on from the last call's last round
    # (the study's checkpoint). The study's summary and figures come back in explore10x.tgz.
    explore-10x) step explore-10x 560 python3 -m devjax.cli run configs/paper.yaml \
      --stages 1,5 --quiet --out runs/explore10x backend=cpu stage1.compare=false \
      exploration.budget_scale=10 exploration.rounds=20 exploration.stage1=false \
      ${EXPLORE_SET:-}
      (cd runs && find explore10x \( -name '*.json' -o -name '*.png' -o -name '*.md' \) \
        -print0 | tar czf "$OUT/explore10x.tgz" --null -T -) ;;
    # Scenes of K objects (issue 32): the rollout at K = 1, 2, 3 on the card and on the
    # host's cores (what a second object costs each engine per step), and MJX against the
    # CPU engine on two-object sequences (contact patterns, step by step).
    scenes) for k in 1 2 3; do
        step "rollout-k$k" 100 $BENCH rollout --backend mjx \
          --batches 4096 --no-warmup --objects "$k" --tag "k$k"
        step "rollout-k$k-host" 60 $BENCH rollout --backend cpu \
          --batches 1024 --threads "$(nproc)" --objects "$k" --tag "k$k-host"
      done ;;
    sequences) step sequences 300 python3 benchmarks/bench_sequences.py --n 512 \
      --threads "$(nproc)" ;;
    # Stage III's planning throughput (issue 33): goals planned per second, grid and beam
    # search, vmapped over 1,024 and 16,384 goals on the card.
    planning) step planning 200 $BENCH planning --goals 1024 16384 \
      --chunk 256 ;;
    # Teaching rounds on the card's engine (MJX; perception on the host's cores): needs a
    # run with Stage II in runs/bench-teaching (carry it: stage1/, stage2/, config.yaml).
    # 32 tutors a rule (rounds of ~96 attempts), the peer on 8 of them one at a time; then
    # the CPU engine on the host's cores, the same rounds.
    teaching) step teaching 330 python3 benchmarks/bench_teaching.py --run runs/bench-teaching \
      --tutors 32 --rounds 2 --peer-max 8 --backend mjx
      step teaching-host 230 python3 benchmarks/bench_teaching.py --run runs/bench-teaching \
      --tutors 32 --rounds 2 --peer-max 8 --backend cpu ;;
    # The same, small enough for a call with under 8 minutes of device time left: 16
    # tutors a rule (rounds of ~48 attempts), one timed round, the peer on 6 attempts.
    teaching-short) step teaching 270 python3 benchmarks/bench_teaching.py \
      --run runs/bench-teaching --tutors 16 --rounds 1 --peer-max 6 --backend mjx
      step teaching-host 110 python3 benchmarks/bench_teaching.py --run runs/bench-teaching \
      --tutors 16 --rounds 1 --peer-max 6 --backend cpu ;;
    # Issue 36/37: throughput against card count on a host of several GPUs (every card
    # seen; the same total work and per-card batch at every count).
    scaling) step scaling 560 python3 benchmarks/bench_scaling.py --swipes 65536 \
      --per-device 4096 --perceive --xmeans 1000000x400 --svm 2000 --tag cards ;;
    # Issue 52's table, one card: MuJoCo C on the host's cores (its rate is flat beyond a
    # thousand worlds), MJX-JAX and MJX-Warp at 4,096, 16,384 and 65,536 worlds (warmed up
    # at 4,096, which also builds MJX-Warp's kernels; the first run after the ahead-of-time
    # build above it), and each GPU engine's contact patterns against MuJoCo C on 512 swipes.
    # engines-jax and engines-warp fit a call each; engines-warp needs Warp (above).
    engines-jax) step engines-host 60 $BENCH rollout --backend cpu --batches 1024 \
      --threads "$(nproc)" --no-peer --tag engines-host
      step engines-mjx 330 $BENCH rollout --backend mjx --batches 4096 16384 65536 \
      --warmup-max 4096 --no-peer --tag engines
      step parity512-mjx 120 python3 benchmarks/bench_parity.py --n 512 \
      --threads "$(nproc)" --engine mjx ;;
    engines-warp) step engines-warp 420 $BENCH rollout --backend mjx-warp \
      --batches 4096 16384 65536 --warmup-max 4096 --no-peer --tag engines
      step parity512-warp 150 python3 benchmarks/bench_parity.py --n 512 \
      --threads "$(nproc)" --engine mjx-warp ;;
    # Scenes of K = 1, 2, 4 objects on the MJX engines (issue 52), 4,096 worlds.
    scenes-mjx) for k in 1 2 4; do
        step "rollout-k$k-mjx" 110 $BENCH rollout --backend mjx --batches 4096 --no-warmup \
          --no-peer --objects "$k" --tag "k$k"
      done ;;
    scenes-warp) for k in 1 2 4; do
        step "rollout-k$k-warp" 110 $BENCH rollout --backend mjx-warp --batches 4096 \
          --no-peer --objects "$k" --tag "k$k"
      done ;;
    # The paper configuration end to end with the physics on each GPU engine (issue 52).
    paper-mjx) step paper-mjx 560 python3 benchmarks/bench_pipeline.py --cold-only \
      --set backend=mjx ;;
    paper-warp) step paper-warp 560 python3 benchmarks/bench_pipeline.py --cold-only \
      --set backend=mjx-warp ;;
    # Stages I and II at ten times the paper's Stage II executions (affordance, effect and
    # in-hand trials x 10), the physics on MJX-Warp.
    stage2-10x-warp) step stage2-10x-warp 560 python3 benchmarks/bench_pipeline.py \
      --stages 1,2 --cold-only --set backend=mjx-warp --set stage2.affordance_trials=50 \
      --set stage2.effect_trials=60 --set stage2.in_hand_trials=40 ;;
    *) echo "unknown step $s" >&2 ;;
  esac
done
