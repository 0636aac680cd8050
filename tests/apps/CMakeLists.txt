# Tests of apps/ (one executable per source unit): the command-line
# conventions of apps/cli.h, on the real `hrsg` (docs/cli.md).
hrsg_add_test(cli_test SOURCES cli_test.cc RUNS_CLI LIBS hrsg::test_support LABELS integration)
