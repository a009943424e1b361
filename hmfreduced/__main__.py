import sys

try:
    from .cli import main
except KeyboardInterrupt:          # Ctrl-C while the package is still importing
    print("hmfreduced: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
