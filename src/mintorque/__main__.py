from mintorque.entry import entry

entry()
