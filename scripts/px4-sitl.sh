#!/usr/bin/env bash
# Start / stop a headless PX4 SITL instance (SIH quadrotor, no Gazebo) from a user's PX4 build.
#
#   scripts/px4-sitl.sh start [--mocap] [BUILD_DIR]    # BUILD_DIR or $PX4_SITL_DIR: PX4-Autopilot/build/px4_sitl_default
#   scripts/px4-sitl.sh stop  [--mocap] [BUILD_DIR]
#   scripts/px4-sitl.sh status [--mocap] [BUILD_DIR]
#
# PX4_SITL_RUN=FOLDER runs it in its own folder (its own parameters and ULogs; default BUILD_DIR/rootfs).
# --mocap: PX4's EKF2 fuses motion capture instead of GPS + baro, as on the real drone with a mocap bridge:
# run folder BUILD_DIR/rootfs-mocap (unless PX4_SITL_RUN), whose EKF2 parameters are set once
# (fly/px4/sih_mocap.py MOCAP_SETUP_PARAMS: EKF2_EV_CTRL 15, EKF2_HGT_REF vision, GPS/baro off, EKF2 noise model,
# the grasp's MPC_XY_* position tuning), and the bridge
# `python -m fly.px4.sih_mocap` (SIH's truth -> PX4 as vision ODOMETRY) runs beside PX4, started before it and
# stopped after it by its own PID (PX4_SITL_MOCAP_ARGS passes it options, e.g. --no-velocity for pose only).
# PYTHON picks its interpreter (default: the project's .venv, else python3).
# PX4 sends offboard MAVLink to UDP 14540 (`softdrone fly mission --connect udpin:0.0.0.0:14540`) and
# logs ULogs under BUILD_DIR/rootfs/log/. Both set-ups give SIH the soft drone's drag (SIH_AIRFRAME_PARAMS).
# How to build it: ../shared/px4-sitl/RECIPE.md.
# `start` waits until PX4 reports "Ready for takeoff" (it refuses to arm before), prints the PID and the
# console log; `stop` ends exactly that process (by its recorded PID, never by name).
# Exit status: 0 ok, 2 bad usage or no PX4 build, 1 PX4 did not come up / did not stop.
set -euo pipefail

cmd=${1:-}
shift || true
mocap=0
if [ "${1:-}" = --mocap ]; then mocap=1; shift; fi
dir=${1:-${PX4_SITL_DIR:-}}
die() { echo "px4-sitl: $*" >&2; exit "${2:-2}"; }

case "$cmd" in start|stop|status) ;; *) die "usage: scripts/px4-sitl.sh start|stop|status [--mocap] [BUILD_DIR] (or set PX4_SITL_DIR)";; esac
[ -n "$dir" ] || die "no PX4 build given: pass BUILD_DIR or set PX4_SITL_DIR to PX4-Autopilot/build/px4_sitl_default (how to build it: ../shared/px4-sitl/RECIPE.md)"
[ -d "$dir" ] || die "no PX4 build at $dir (folder missing; build PX4 SITL first: ../shared/px4-sitl/RECIPE.md)"
dir=$(cd "$dir" && pwd)
[ -x "$dir/bin/px4" ] || die "no PX4 build at $dir: bin/px4 is missing (run 'ninja px4' there; ../shared/px4-sitl/RECIPE.md)"
[ -d "$dir/etc/init.d-posix" ] || die "no PX4 build at $dir: etc/init.d-posix is missing (an incomplete build?)"

if [ "$mocap" = 1 ]; then run=${PX4_SITL_RUN:-$dir/rootfs-mocap}; else run=${PX4_SITL_RUN:-$dir/rootfs}; fi
pidfile=$run/px4-sitl.pid
log=$run/px4-sitl.log
root=$(cd "$(dirname "$0")/.." && pwd)
bridge_pidfile=$run/sih-mocap.pid
bridge_log=$run/sih-mocap.log
if [ -x "$root/.venv/bin/python" ]; then py=${PYTHON:-$root/.venv/bin/python}; else py=${PYTHON:-python3}; fi

alive() {  # the recorded PID is alive and still our px4 binary (a reused PID is not ours)
  local pid=$1 exe
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 1
  exe=$(readlink -f "/proc/$pid/exe" 2>/dev/null || true)
  [ "$exe" = "$(readlink -f "$dir/bin/px4")" ] && return 0
  # just forked by this script (the PID cannot be reused yet): bash or setsid may not have exec'd px4 yet
  [ "${2:-}" = starting ]
}
recorded() { [ -f "$pidfile" ] && cat "$pidfile" || true; }
bridge_alive() {  # the recorded bridge PID is alive and still runs fly.px4.sih_mocap
  local pid=$1
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null && tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -q "fly.px4.sih_mocap"
}
stop_bridge() {
  local pid
  pid=$([ -f "$bridge_pidfile" ] && cat "$bridge_pidfile" || true)
  if bridge_alive "$pid"; then
    kill -TERM "$pid"
    for _ in $(seq 1 10); do bridge_alive "$pid" || break; sleep 0.3; done
    bridge_alive "$pid" && kill -KILL "$pid"
    echo "px4-sitl: stopped the mocap bridge, PID $pid"
  fi
  rm -f "$bridge_pidfile"
}
start_bridge() {
  # started directly (no subshell), so that $! is the bridge's own PID
  PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" setsid "$py" -m fly.px4.sih_mocap ${PX4_SITL_MOCAP_ARGS:-} >"$bridge_log" 2>&1 </dev/null &
  echo $! >"$bridge_pidfile"
}

case "$cmd" in
status)
  pid=$(recorded)
  if alive "$pid"; then echo "px4-sitl: running, PID $pid (log $log)"; else echo "px4-sitl: not running"; exit 1; fi
  ;;
start)
  pid=$(recorded)
  alive "$pid" && die "already running (PID $pid); stop it first: scripts/px4-sitl.sh stop" 1
  mkdir -p "$run"
  [ -e "$run/etc" ] || ln -s "$dir/etc" "$run/etc"  # PX4 reads its start-up scripts from ROOTFS/etc
  params=$(cd "$root" && PYTHONPATH="$root" "$py" -c 'from fly.px4.sih_mocap import MOCAP_SETUP_PARAMS as P, params_line; print(params_line(P))')
  if [ "$mocap" = 1 ] && [ "$(cat "$run/mocap-params-set" 2>/dev/null || true)" != "EKF2 fuses vision (mocap), no GPS/baro: $params" ]; then
    # first mocap start in this folder (or other parameters than last time): boot once on GPS (it gets ready),
    # set EKF2's mocap parameters, save, stop
    # (with the bridge up: a folder set up before fuses vision only and gets ready on it)
    stop_bridge >/dev/null; start_bridge
    PX4_SITL_RUN=$run "$0" start "$dir" >/dev/null || { stop_bridge >/dev/null; die "PX4 did not start to set the mocap parameters" 1; }
    for kv in $params; do (cd "$run" && "$dir/bin/px4-param" set "${kv%%=*}" "${kv#*=}" >/dev/null); done
    (cd "$run" && "$dir/bin/px4-param" save >/dev/null)
    sleep 1
    PX4_SITL_RUN=$run "$0" stop "$dir" >/dev/null
    stop_bridge >/dev/null
    echo "EKF2 fuses vision (mocap), no GPS/baro: $params" >"$run/mocap-params-set"
  fi
  if [ "$mocap" = 1 ]; then stop_bridge >/dev/null; start_bridge; fi
  cd "$run"
  # -d: no interactive shell (headless); ROOTFS = the run folder (parameters, dataman, ULogs live there);
  # SIH is PX4's own simulator, nothing else to start
  PX4_SIM_MODEL=${PX4_SIM_MODEL:-sihsim_quadx} PX4_SIMULATOR=sihsim \
    setsid "$dir/bin/px4" -d "$run" >"$log" 2>&1 </dev/null &
  pid=$!
  echo "$pid" >"$pidfile"
  timeout_s=${PX4_SITL_START_TIMEOUT:-90}
  for _ in $(seq 1 $((timeout_s * 2))); do
    if ! alive "$pid" starting; then
      rm -f "$pidfile"
      [ "$mocap" = 1 ] && stop_bridge
      tail -20 "$log" >&2 || true
      die "PX4 exited during start-up (log $log)" 1
    fi
    if grep -q "Ready for takeoff" "$log" 2>/dev/null; then
      # SIH's airframe as the soft drone (fly/px4/sih_mocap.py SIH_AIRFRAME_PARAMS), live: SIH reads updates
      airframe=$(cd "$root" && PYTHONPATH="$root" "$py" -c 'from fly.px4.sih_mocap import SIH_AIRFRAME_PARAMS as P, params_line; print(params_line(P))')
      for kv in $airframe; do
        if ! (cd "$run" && "$dir/bin/px4-param" set "${kv%%=*}" "${kv#*=}" >/dev/null); then
          kill -TERM "$pid" 2>/dev/null || true; sleep 2; kill -KILL "$pid" 2>/dev/null || true
          rm -f "$pidfile"; [ "$mocap" = 1 ] && stop_bridge
          die "could not set ${kv%%=*} on PX4 (log $log); stopped it" 1
        fi
      done
      echo "px4-sitl: PX4 SIH running, PID $pid, ready for take-off; MAVLink offboard on udp 14540; log $log; ULogs in $run/log/"
      [ "$mocap" = 1 ] && echo "px4-sitl: EKF2 on mocap from SIH's truth (bridge PID $(cat "$bridge_pidfile"), log $bridge_log)"
      exit 0
    fi
    sleep 0.5
  done
  echo "px4-sitl: PX4 (PID $pid) not ready for take-off within ${timeout_s} s; stopping it" >&2
  kill -TERM "$pid" 2>/dev/null || true
  sleep 2
  kill -KILL "$pid" 2>/dev/null || true
  rm -f "$pidfile"
  [ "$mocap" = 1 ] && stop_bridge
  exit 1
  ;;
stop)
  pid=$(recorded)
  if ! alive "$pid"; then rm -f "$pidfile"; [ "$mocap" = 1 ] && stop_bridge; echo "px4-sitl: not running"; exit 0; fi
  kill -TERM "$pid"
  for _ in $(seq 1 20); do alive "$pid" || break; sleep 0.5; done
  if alive "$pid"; then kill -KILL "$pid"; sleep 0.5; fi
  alive "$pid" && die "PID $pid did not stop" 1
  rm -f "$pidfile"
  echo "px4-sitl: stopped PID $pid"
  [ "$mocap" = 1 ] && stop_bridge
  true
  ;;
esac
