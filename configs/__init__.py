"""The training and env configs, installed with masp as ``masp.configs`` so that they resolve by name."""
