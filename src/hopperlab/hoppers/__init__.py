"""The hoppers: the paper's presets, the roach's tripod made to retrace a gait, and families
(a hopper as a function of its design parameters)."""
