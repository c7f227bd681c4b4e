import os

# highway-env renders black frames with SDL's dummy driver; "offscreen" works headless.
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
