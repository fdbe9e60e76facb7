"""Perception of pack components: synthetic detection data, an object detector and a model-based tracker."""
