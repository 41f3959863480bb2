"""What a run's results mean: metrics, disturbance and response analysis, the
ideal-versus-contact comparison, the stability prediction and the continuous-time reference."""
