# console: the operator's web page (airgait_bringup.console).  Open http://127.0.0.1:8080/ on the
# machine running the graph.  Any host other than loopback needs a token of at least 16
# characters (or AIRGAIT_CONSOLE_TOKEN in the environment); the page is then opened as
# http://HOST:8080/?token=TOKEN.  Every parameter, its default, unit and range is in
# src/airgait_bringup/airgait_bringup/params/console.yaml (README, "Parameters"); the
# defaults run as shipped (the launch file sets plant_node).
/**/console:
  ros__parameters: {}
