<?xml version="1.0" encoding="UTF-8"?>
<!-- The signal program of C, 13 s: the pedestrian light is red 6 s, green 5 s, yellow 2 s
     (runtime/crosswalk/env.py's light_durations). Link order: 0 oncoming lane, 1 the car's lane,
     2 the crossing. The cars' signal turns yellow 2 s before the pedestrians get green. The
     episode starts at a uniformly random point of the cycle (the env sets the phase). -->
<tlLogics>
  <tlLogic id="C" type="static" programID="crosswalk" offset="0">
    <phase duration="4" state="GGr"/>
    <phase duration="2" state="yyr"/>
    <phase duration="5" state="rrG"/>
    <phase duration="2" state="rry"/>
  </tlLogic>
</tlLogics>
