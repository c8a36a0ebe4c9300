"""`fosc-mj lab`: a local page to turn the knobs (scenario, controllers, gains, an effect and its
magnitude, or a demo) and see z1, u and theta_hat of every run side by side.

- `knobs`: what the page can set, turned into the runs (the CLI's own validation and messages);
- `page`: the Bokeh document: the widgets, the plots, the metrics table, the demo note;
- `server`: Bokeh's server on 127.0.0.1 only, with the recording of the last runs to download.
"""
