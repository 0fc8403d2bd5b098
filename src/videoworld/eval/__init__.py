"""Evaluation: frame-model quality, Video-GoBench metrics, figures."""
