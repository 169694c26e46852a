"""Allow ``python -m uavtl_cli``."""

from uavtl_cli.cli.main import main

if __name__ == "__main__":
    main()
