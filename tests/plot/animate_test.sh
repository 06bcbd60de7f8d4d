#!/usr/bin/env bash
# scripts/animate_run.py on a short 3-D lumped run: a GIF always, an MP4
# when ffmpeg is there (its frame count checked by ffprobe), the GIF
# fallback when ffmpeg is not on PATH, and a clear refusal for N = 1.
#   animate_test.sh TETHERSIM SOURCE_DIR
set -euo pipefail
bin="$(realpath "$1")" src="$(realpath "$2")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
anim=("/usr/bin/python3" "$src/scripts/animate_run.py")
"$bin" run "$src/cases/paper_closed_loop.toml" --set tether.segments=8 --set simulation.t_end=1 \
  --set simulation.output_dt=0.05 --set "target.velocity=[-2.0, 0.5, 0.2]" -o run.h5 2>/dev/null
"${anim[@]}" run.h5 -o run.gif --frames 12 > /dev/null
/usr/bin/python3 -c "
from PIL import Image
im = Image.open('run.gif'); n = 0
try:
    while True: n += 1; im.seek(im.tell() + 1)
except EOFError: pass
assert n == 12, n"
if command -v ffmpeg >/dev/null; then
  "${anim[@]}" run.h5 -o run.mp4 --frames 12 > /dev/null
  frames=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 run.mp4)
  [[ "$frames" == 12 ]] || { echo "animate_test: $frames frames in the MP4"; exit 1; }
fi
# Without ffmpeg on PATH: the GIF fallback, said on stderr.
PATH="/nonexistent" /usr/bin/python3 "$src/scripts/animate_run.py" run.h5 -o fallback.mp4 --frames 5 2> err.txt > /dev/null
[[ -s fallback.gif ]] && grep -q "no ffmpeg" err.txt || { cat err.txt; echo "animate_test: no GIF fallback"; exit 1; }
"$bin" run "$src/cases/paper_closed_loop.toml" --set simulation.t_end=1 -o single.h5 2>/dev/null
if "${anim[@]}" single.h5 -o single.gif 2> err.txt; then echo "animate_test: N = 1 accepted"; exit 1; fi
grep -q "single-spring run" err.txt
echo "animate_test: ok"
