"""State estimation from motion-capture frames (no rclpy): see ``team_estimator.py``."""
