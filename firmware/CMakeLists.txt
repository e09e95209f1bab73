# The AVR firmware and its simavr harness (issue: the real bench). Nothing yet.
