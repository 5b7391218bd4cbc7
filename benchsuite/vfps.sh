#!/bin/bash
# Viewer frame rate while orbiting, under a private Xvfb (needs Xvfb and xdotool).
#
# usage: benchsuite/vfps.sh BINARY [motion-factor] [scene]
#   BINARY        a gtubes binary (`gtubes view` is run)
#   motion-factor 1 = full resolution while moving (default), 2 = half, ...
#   scene         default /tmp/scenes/neuron_1m.tubes (`gen.py neuron --links 1000000`)
# env:
#   VFPS_DRIVER=procs (default) one xdotool process per pointer move (500 moves 8 ms apart);
#               one: the same moves from a single xdotool process (the driver's own CPU is
#               then a few ms instead of one process start per move)
#   VFPS_DISPLAY=:57 the display number
#
# Prints the fps and Mrays/s read from the title four times during the 4-second drag, the
# CPU seconds of Xvfb and of the driver over the drag, the camera at the end of the drag
# (the `C` key: options for `gtubes render`/`gtubes bench`) and the viewer's own breakdown
# of the full-resolution frames (GTUBES_VIEW_TRACE, printed when the viewer quits on Esc).
B=$1; MF=${2:-1}; SCENE=${3:-/tmp/scenes/neuron_1m.tubes}; D=${VFPS_DISPLAY:-:57}
DRIVER=${VFPS_DRIVER:-procs}
LOG=$(mktemp /tmp/vfps.XXXXXX)
Xvfb $D -screen 0 1280x1024x24 >/dev/null 2>&1 & XP=$!
sleep 1
GTUBES_VIEW_TRACE=1 DISPLAY=$D $B view "$SCENE" --size 1024x768 --threads 2 --motion-factor $MF \
    >$LOG.out 2>$LOG.err & VP=$!
sleep 4
WID=$(DISPLAY=$D xdotool search --name "gtubes view" | head -1)
# utime + stime of a process, in clock ticks.
ticks() { awk '{ s = $0; sub(/^.*\) /, "", s); split(s, f, " "); print f[12] + f[13] }' /proc/$1/stat; }
X0=$(ticks $XP)
DISPLAY=$D xdotool mousemove --window $WID 300 300 mousedown 1
if [ "$DRIVER" = one ]; then
    ARGS=(); for i in $(seq 1 500); do ARGS+=(mousemove_relative -- 1 0 sleep 0.008); done
    ( TIMEFORMAT='driver CPU %U user + %S sys s'; time DISPLAY=$D xdotool "${ARGS[@]}" mouseup 1 ) 2>$LOG.drv &
else
    ( TIMEFORMAT='driver CPU %U user + %S sys s'; time ( for i in $(seq 1 500); do DISPLAY=$D xdotool mousemove_relative -- 1 0; sleep 0.008; done; DISPLAY=$D xdotool mouseup 1 ) ) 2>$LOG.drv &
fi
MP=$!
for s in 1 2 3 4; do sleep 1; DISPLAY=$D xdotool getwindowname $WID | grep -o "[0-9.]* fps, [0-9.]* Mrays/s"; done
wait $MP
X1=$(ticks $XP)
echo "Xvfb CPU $(( X1 - X0 )) ticks (1/100 s) over the drag; $(cat $LOG.drv) ($DRIVER)"
sleep 0.5
DISPLAY=$D xdotool windowfocus $WID 2>/dev/null; DISPLAY=$D xdotool key c
sleep 0.3
DISPLAY=$D xdotool key Escape
for i in $(seq 1 50); do kill -0 $VP 2>/dev/null || break; sleep 0.1; done
kill $VP 2>/dev/null
grep -- "--camera-pos" $LOG.out | tail -1
grep -v "^note\|first .*frame\|points, .* links" $LOG.err
kill $XP; wait $XP 2>/dev/null
rm -f $LOG $LOG.out $LOG.err $LOG.drv
