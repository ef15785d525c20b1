"""Laws of the arms under gravity (issue 16): the balance upright."""
