"""What the CLI tests share: one call of the CLI's ``main`` with its exit code and stderr."""

from experiments.run import main


def run_cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err
    return code, err
