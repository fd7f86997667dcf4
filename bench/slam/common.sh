# Shared by the bench/slam scripts (sourced, not run).

# make_sequence SIM SCENARIO DIR LOG [DURATION_S]: generates the scenario into DIR once; a
# finished sequence is reused. furrow-sim writes furrow.yaml before the images, so a marker
# (.complete) tells a finished one from an interrupted one, which is generated again.
make_sequence() {
  local sim=$1 scenario=$2 dir=$3 log=$4 duration=${5:-}
  if [[ ! -f $dir/.complete ]]; then
    rm -rf "$dir"
    "$sim" --scenario "$scenario" ${duration:+--duration $duration} --out "$dir" > "$log"
    touch "$dir/.complete"
  fi
}

# rig_config SRC DST ["KEY: VALUE" ...]: copies the rig config SRC to DST with each KEY's line
# replaced by "KEY: VALUE" (added when SRC has none).
rig_config() {
  local src=$1 dst=$2 kv key
  shift 2
  cp "$src" "$dst"
  for kv in "$@"; do
    key=${kv%%:*}
    grep -v "^$key:" "$dst" > "$dst.tmp" || true
    mv "$dst.tmp" "$dst"
    echo "$kv" >> "$dst"
  done
}
