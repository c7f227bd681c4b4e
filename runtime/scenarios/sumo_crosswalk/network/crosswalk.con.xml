<?xml version="1.0" encoding="UTF-8"?>
<!-- The zebra crossing: 3 m wide (runtime/crosswalk/scene.py's ZEBRA_WIDTH), across both lanes
     on the west side of C; signalised, so prioritised (the light decides, not a yield rule). -->
<connections>
  <crossing node="C" edges="in back_out" priority="true" width="3"/>
</connections>
