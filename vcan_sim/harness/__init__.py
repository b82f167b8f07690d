"""What runs the product against something other than a rover: stand-ins and rigs."""
