from qrbp.cli import entry

entry()
