"""Agents without a language model: they write command lines like an LLM would."""
