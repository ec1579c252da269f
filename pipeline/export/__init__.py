"""Recorded episodes → chat-format training sets (`matcha export`)."""
