"""``amble serve``: a running runtime steered live by a web panel and an HTTP + WebSocket API.

``control`` (validated commands), ``loop_side`` (what runs on the loop's thread), ``process`` (the servers'
own process and its pipe), ``api`` (FastAPI on uvicorn), ``panel`` (viser), ``security`` (who may connect).
docs/architecture.md, "Live: amble serve", draws how they meet.
"""
