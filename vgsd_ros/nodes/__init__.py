"""Thin rclpy nodes wiring topics to the pure layers; no learning logic of their own."""
