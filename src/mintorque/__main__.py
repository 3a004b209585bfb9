from mintorque.cli import entry

entry()
