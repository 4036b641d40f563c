#!/bin/sh
# make demo: the main job with its default settings (filled in as the engines land).
set -eu
GP=$1
OUT=$2
mkdir -p "$OUT"
"$GP" --help
