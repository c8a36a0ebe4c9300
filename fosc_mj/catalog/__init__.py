"""The controller catalogue: every controller's registration (its gains section, builder and search
space). It sits below `scenario`, which reads it to validate a scenario's sections.

- `controllers`: the registry (`CONTROLLERS`, `build_controller`, `gains_of`, `register`);
- `search_space`: the search spaces `fosc-mj tune` samples, one per tunable controller.
"""
