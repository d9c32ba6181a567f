"""Figures mirroring the thesis's, the tooth-frame views of a demonstration, the FCE report."""
