"""Diagnostics: the ladder that tells a broken controller, data or input from a weak policy, and the
studies behind input choices. Each is a command, ``python -m dexbev.diagnostics.<name>``:

* ``replay``: a demo's own chunks through the evaluation controller (ladder step 1);
* ``input_check``: live evaluation inputs against the cached training inputs (step 3);
* ``chunk_fit``: a checkpoint's chunks against the demos', by task phase (step 3);
* ``camera_invariance``: the BEV and the chunks when only the camera moves;
* ``noise_screen``: evaluation settings on tuning seeds that no table reports;
* ``bev_quality``: BEV input quality per camera size, grid and hole filling;
* ``layout_parts``: a checkpoint under each part of the layout alone, on tuning seeds.
"""
