"""Scaling past one machine: data-parallel training (``torch.distributed``) and Ray fan-out of
tracking and evaluation. Heavy packages (torch.distributed, ray) are imported inside the functions."""
