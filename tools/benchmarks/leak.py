"""Heap leak check: 100,000 frames of board code on the real MicroPython interpreter.

Runs ``tools.budget`` with a 100,000-frame leak run per profile and prints the heap slope in
bytes per frame (``docs/budget.md``). Takes several minutes per profile; set ``LEAK_FRAMES`` to
shorten it.
"""
import os
import subprocess
import sys


def main():
    frames = os.environ.get("LEAK_FRAMES", "100000")
    for profile in ("4.4", "4.6"):
        print("profile %s, %s frames:" % (profile, frames), flush=True)
        subprocess.run([sys.executable, "-m", "tools.budget", "--profile", profile,
                        "--leak-frames", frames], check=False)


if __name__ == "__main__":
    main()
