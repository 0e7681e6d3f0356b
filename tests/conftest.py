import os

import matplotlib

# Figures are drawn off-screen in the suite; set before pyplot is imported anywhere.
os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")
