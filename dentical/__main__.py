from dentical.cli import main

main()
