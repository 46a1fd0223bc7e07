"""TRACE Paw firmware entry point: force and terrain over the link (board/lib/app.py)."""
import app

app.App().run()
